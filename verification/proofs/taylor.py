"""Taylor models in ``alpha_h``: enclosures of the follower over a wide ``alpha`` box that keep the
dependency on ``alpha_h`` which plain balls lose.

A **Taylor model** of degree ``N`` of a function ``f`` on ``|t| <= w`` (``t = alpha_h - alpha_c``) is
a polynomial ``p(t) = sum_k c_k t^k`` with arb-ball coefficients and a remainder bound ``r >= 0``
such that ``f(t) in p(t) + [-r, r]`` for every ``|t| <= w`` (for the exact ``c_k`` inside the balls).
Arithmetic on Taylor models (:class:`TM`, :class:`TMat`) is exact on the polynomial parts up to
degree ``N``; what a product pushes above ``N``, and every product with a remainder, is bounded over
``|t| <= w`` and added to the remainder. A division uses the series reciprocal of the divisor's
polynomial and bounds ``1 - b d`` over the box; a linear solve ``H X = -F`` takes ``X``'s
coefficients from the coefficient recursion and bounds ``X - X_poly = -H^{-1} (H X_poly + F)``
with ``||H(t)^{-1}||_inf <= ||H_0^{-1}||_inf / (1 - ||H_0^{-1}||_inf ||H(t) - H_0||_inf)``.

The whole chain of :mod:`verification.proofs.chain` (Theorem 1, the condensed Theorem 2 law, the
closed loop) runs unchanged on them: ``alpha_h = alpha_c + t`` is the model ``[alpha_c, 1, 0, ...]``
with remainder 0. The result, ``A(t) = sum_k A_k t^k + E_A`` with ``|E_A| <= r_A`` entrywise, has
point-like coefficients: a plain ball chain over an ``alpha`` box of half-width 1e-2 gives ``A``
a radius of about 6 (``headway``), a Taylor model of degree 4 a remainder below 1e-9 and
coefficient radii of a few ulps.

Remainders are bounded in binary64 from the balls' upper moduli, with a relative allowance
:data:`ALLOWANCE` (each bound is a sum of fewer than 1e4 non-negative terms, each rounded once).

The certificate of one ``alpha`` x ``theta`` box (:meth:`TaylorLTI.bound`)
---------------------------------------------------------------------------
The models' coefficients are taken as binary64 matrices (their radii join the remainders) and the
rest is floating point with a-priori rounding-error bounds (a ``k``-term complex dot product errs by
at most ``gamma_k = 2 (2k + 8) u / (1 - (2k + 8) u)`` of the sum of moduli, :func:`_gamma`;
Frobenius norms bound spectral ones). At the box centre ``z = exp(j theta)``:

1. the resolvent as a series in ``t``: ``R_0 = (z I - A_0)^{-1}``,
   ``R_k = R_0 sum_{i=1..k} A_i R_{k-i}``; with the residuals ``E_k`` of the recursion and the
   orders above the degree, ``I - (z I - A(t)) R_poly(t) = eps(t)`` is bounded in norm, and
   ``||R - R_poly|| <= ||R_poly|| eps / (1 - eps)`` (``eps < 1/2`` required);
2. ``X(t) = C R B + D`` (the response at ``z``) and ``Y(t) = C R^2 B`` as polynomial products, the
   coefficients kept up to the degree (the dependency on ``alpha`` kept: this is what plain balls
   lose), the rest bounded by norms;
3. in ``theta``, the resolvent identity ``R(z') = R - delta R^2 + delta^2 R^2 R(z')`` (``delta =
   z' - z``, ``|delta| <= |s|``, ``|delta - j z s| <= s^2/2``, ``s = theta' - theta``) gives
   ``G(s, t) = X_0 + t X_1 - j z s Y_0 + rem`` with ``||rem|| <= e`` from the higher coefficients,
   the tails and ``h^2 ||C R|| ||R(z')|| ||R B||``;
4. a Stein certificate: ``P`` the Lyapunov solution of the balanced ``X_0``; for the affine part
   ``lambda_min(P - G^H P G)`` is concave and ``||P G||`` convex in ``(s, t)``, so their extremes
   over the box are at its four corners; ``min lambda_min > max (2 ||P G|| e + ||P|| e^2)`` proves
   ``P - G^H P G > 0``, hence ``rho(G) < 1``, for every ``G`` of the box.

Internal stability (:meth:`TaylorLTI.stable`) is a Lyapunov certificate at the corners in ``t``, or,
failing that, one at the centre and ``z I - A(t)`` proven invertible on arcs covering the circle.
"""

from __future__ import annotations

import math

import numpy as np

from hm_controller.validation import ParameterError

from .certificates import no_crossing
from .chain import follower_chain
from .enclosure import WITNESS_MARGIN, Enclosure
from .intervals import arb, arb_mat, require_flint

__all__ = ["TM", "TMat", "TaylorLTI", "domain", "alpha_model", "chain_models", "ALLOWANCE", "EIG_REL"]

#: Relative allowance on the floating-point sums that bound remainders (rounding of < 1e4 terms).
ALLOWANCE = 1e-12


class _Domain:
    """Degree ``n`` and half-width ``w`` of the Taylor models being built (one evaluation at a time)."""

    n = 4
    w = 0.0
    pw = (1.0,)


def domain(w: float, n: int) -> None:
    """Set the half-width ``w`` [-] of ``t`` and the degree ``n`` of the models built next."""
    if not (isinstance(n, int) and 1 <= n <= 12):
        raise ParameterError(f"Taylor model degree must be an integer in [1, 12], got {n!r}")
    if not (math.isfinite(w) and 0.0 <= w <= 0.5):
        raise ParameterError(f"Taylor model half-width must lie in [0, 0.5], got {w!r}")
    _Domain.n, _Domain.w = n, float(w)
    _Domain.pw = tuple(float(w) ** k for k in range(2 * n + 2))


def _ub(x) -> float:
    """Upper bound of ``|x|`` for an arb (or a number)."""
    if isinstance(x, arb):
        return abs(float(x.mid())) + float(x.rad())
    return abs(float(x))


class TM:
    """A scalar Taylor model ``sum_k c[k] t^k + [-r, r]`` on the current :func:`domain`."""

    __slots__ = ("c", "r", "_u")
    MATRIX = None       # TMat, set below: the matrix class of the ball chain for this scalar type

    def __init__(self, c, r: float = 0.0):
        self.c = c
        self.r = r
        self._u = None

    def u(self):
        """Upper moduli of the coefficients (cached)."""
        if self._u is None:
            self._u = [_ub(a) for a in self.c]
        return self._u

    def bound(self) -> float:
        """Upper bound of ``|p(t)|`` over the domain (without the remainder)."""
        pw = _Domain.pw
        return sum(a * pw[k] for k, a in enumerate(self.u())) * (1 + ALLOWANCE)

    def __add__(self, o):
        if isinstance(o, TM):
            return TM([a + b for a, b in zip(self.c, o.c)], self.r + o.r)
        c = list(self.c)
        c[0] = c[0] + o
        return TM(c, self.r)

    __radd__ = __add__

    def __neg__(self):
        return TM([-a for a in self.c], self.r)

    def __sub__(self, o):
        return self + (-o)

    def __rsub__(self, o):
        return (-self) + o

    def __mul__(self, o):
        if not isinstance(o, TM):
            return TM([a * o for a in self.c], self.r * _ub(o))
        a, b, n, pw = self.c, o.c, _Domain.n, _Domain.pw
        c = [sum((a[i] * b[k - i] for i in range(1, k + 1)), a[0] * b[k]) for k in range(n + 1)]
        ua, ub = self.u(), o.u()
        high = sum(ua[i] * ub[j] * pw[i + j] for i in range(1, n + 1) for j in range(n + 1 - i, n + 1))
        r = self.bound() * o.r + o.bound() * self.r + self.r * o.r + high * (1 + ALLOWANCE)
        return TM(c, r)

    __rmul__ = __mul__

    def inv(self):
        """``1 / self``: series reciprocal ``d`` of the polynomial and ``|1/b - d| <= |1 - b d| / min |b|``."""
        b, n, pw = self.c, _Domain.n, _Domain.pw
        b0i = 1 / b[0]
        d = [b0i]
        for k in range(1, n + 1):
            d.append(-b0i * sum((b[j] * d[k - j] for j in range(2, k + 1)), b[1] * d[k - 1]))
        dm = TM(d)
        ub, ud = self.u(), dm.u()
        high = sum(ub[i] * ud[j] * pw[i + j] for i in range(1, n + 1) for j in range(n + 1 - i, n + 1))
        eta = (high + self.r * dm.bound()) * (1 + ALLOWANCE)
        m = abs(float(b[0].mid())) - float(b[0].rad()) if isinstance(b[0], arb) else abs(float(b[0]))
        m -= sum(ub[k] * pw[k] for k in range(1, n + 1)) * (1 + ALLOWANCE) + self.r
        if not m > 0.0:
            raise ZeroDivisionError("Taylor model: the divisor may vanish on the domain")
        dm.r = eta / m * (1 + ALLOWANCE)
        return dm

    def __truediv__(self, o):
        if not isinstance(o, TM):
            return self * (1 / (o if isinstance(o, arb) else arb(o)))
        return self * o.inv()

    def __rtruediv__(self, o):
        return self.inv() * o


def _abs_mat(M) -> np.ndarray:
    """Entrywise upper moduli of an arb_mat (floats)."""
    return np.array([[abs(float(x.mid())) + float(x.rad()) for x in row] for row in M.tolist()], dtype=float)


def _coef(x, k):
    if isinstance(x, TM):
        return x.c[k]
    return x if k == 0 else 0


class TMat:
    """A matrix Taylor model: coefficient matrices ``C[k]`` (arb_mat) and entrywise remainders ``R``."""

    __slots__ = ("C", "R", "_a")

    def __init__(self, C, R):
        self.C = C
        self.R = R
        self._a = None

    @property
    def V(self):
        """The constant coefficient (the interface of the ball chain's matrix classes)."""
        return self.C[0]

    @classmethod
    def of(cls, rows):
        n = _Domain.n
        C = [arb_mat([[_coef(x, k) for x in r] for r in rows]) for k in range(n + 1)]
        R = np.array([[x.r if isinstance(x, TM) else 0.0 for x in r] for r in rows], dtype=float)
        return cls(C, R.reshape(len(rows), len(rows[0]) if rows else 0))

    def abs_coefs(self):
        """``|C[k]|`` entrywise upper bounds (cached)."""
        if self._a is None:
            self._a = [_abs_mat(M) for M in self.C]
        return self._a

    def bound(self) -> np.ndarray:
        """Entrywise upper bound of ``|sum_k C[k] t^k|`` over the domain."""
        pw = _Domain.pw
        return sum(a * pw[k] for k, a in enumerate(self.abs_coefs())) * (1 + ALLOWANCE)

    def __mul__(self, o):
        n, pw = _Domain.n, _Domain.pw
        A, B = self.C, o.C
        C = []
        for k in range(n + 1):
            S = A[0] * B[k]
            for i in range(1, k + 1):
                S = S + A[i] * B[k - i]
            C.append(S)
        aa, ab = self.abs_coefs(), o.abs_coefs()
        high = np.zeros((self.R.shape[0], o.R.shape[1]))
        for i in range(1, n + 1):
            for j in range(n + 1 - i, n + 1):
                high += (aa[i] @ ab[j]) * pw[i + j]
        R = (self.bound() @ o.R + self.R @ o.bound() + self.R @ o.R + high) * (1 + ALLOWANCE)
        return TMat(C, R)

    def __add__(self, o):
        return TMat([X + Y for X, Y in zip(self.C, o.C)], self.R + o.R)

    def T(self):
        return TMat([X.transpose() for X in self.C], self.R.T.copy())

    def solve_neg(self, F):
        """``X = -self^{-1} F`` (module docstring)."""
        n, pw = _Domain.n, _Domain.pw
        H = self.C
        X = [-H[0].solve(F.C[0])]
        for k in range(1, n + 1):
            S = F.C[k]
            for j in range(1, k + 1):
                S = S + H[j] * X[k - j]
            X.append(-H[0].solve(S))
        Xm = TMat(X, np.zeros(F.R.shape))
        ah, ax = self.abs_coefs(), Xm.abs_coefs()
        res = np.zeros(F.R.shape)
        for i in range(1, n + 1):
            for j in range(n + 1 - i, n + 1):
                res += (ah[i] @ ax[j]) * pw[i + j]
        res = (res + self.R @ Xm.bound() + F.R) * (1 + ALLOWANCE)
        # ||H(t)^{-1}||_inf <= ||H_0^{-1}||_inf / (1 - ||H_0^{-1} (H(t) - H_0)||_inf), the product
        # taken coefficient by coefficient (the dependency kept)
        Hi = H[0].inv()
        aHi = _abs_mat(Hi)
        Hinv = np.max(np.sum(aHi, axis=1))
        dH = aHi @ self.R
        for k in range(1, n + 1):
            dH = dH + _abs_mat(Hi * H[k]) * pw[k]
        delta = np.max(np.sum(dH, axis=1)) * (1 + ALLOWANCE)
        if not Hinv * delta < 1.0:
            raise ZeroDivisionError("Taylor model solve: H(t) may be singular on the domain")
        kappa = Hinv / (1.0 - Hinv * delta) * (1 + ALLOWANCE)
        Xm.R = np.broadcast_to(kappa * np.max(res, axis=0), res.shape).copy()
        return Xm

    def tolist(self):
        rows = [M.tolist() for M in self.C]
        return [[TM([rows[k][i][j] for k in range(len(rows))], float(self.R[i, j]))
                 for j in range(self.R.shape[1])] for i in range(self.R.shape[0])]

    def radius(self) -> float:
        """Largest entrywise remainder [-]."""
        return float(np.max(self.R)) if self.R.size else 0.0


TM.MATRIX = TMat


def alpha_model(alpha_c: float):
    """``alpha_h = alpha_c + t`` as a Taylor model on the current domain."""
    return TM([arb(alpha_c), arb(1)] + [arb(0)] * (_Domain.n - 1))


def chain_models(config, loop, alpha_lo: float, alpha_hi: float, degree: int = 4, driver_scale=None):
    """``(A, B, C, D, gain)`` of :func:`verification.proofs.chain.follower_chain` as :class:`TMat` on
    ``alpha_h in [alpha_lo, alpha_hi]`` (``t`` around the centre, half-width as the domain).

    Parameters
    ----------
    config : hm_controller.core.controller.ControllerConfig
        Controller (constraints assumed inactive).
    loop : verification.lti.LoopParams
        Driver delay, V2V delay and actuator lag.
    alpha_lo, alpha_hi : float
        The ``alpha_h`` box [-].
    degree : int
        Degree of the models in ``t = alpha_h - alpha_c`` [-].
    driver_scale : (flint.arb, flint.arb) or None
        True driver's multipliers of ``q_v``, ``q_g`` [-] (:func:`verification.proofs.chain.follower_chain`).
    """
    require_flint()
    c, w = 0.5 * (alpha_lo + alpha_hi), 0.5 * (alpha_hi - alpha_lo)
    domain(w * (1 + 1e-12), degree)
    return follower_chain(config, alpha_model(c), loop, driver_scale)


# --- the follower over an alpha box, and its certificates -------------------------------------------

#: Unit roundoff of binary64 [-].
_U = 2.0 ** -53
#: Relative backward error allowed for a floating-point symmetric eigenvalue (LAPACK is backward
#: stable: the computed values are exact for a matrix within ``p(n) u ||Q||``, ``p(n) <= 1e5`` here).
EIG_REL = 1e-10


def _gamma(n: int) -> float:
    """Bound on the relative rounding error of an ``n``-term complex dot product (Higham's
    ``gamma_n`` with the complex product's factor, doubled for safety)."""
    k = 2 * (n + 4)
    return 2.0 * k * _U / (1.0 - k * _U)


def _fro(X) -> float:
    """Upper bound of ``||X||_2`` (the Frobenius norm, rounded up)."""
    return float(np.sqrt(np.sum(np.abs(X) ** 2))) * (1 + 1e-12) + 1e-300


def _fros(P) -> np.ndarray:
    """:func:`_fro` of each matrix of a stack ``P`` (shape ``(k, m, n)``)."""
    return np.sqrt(np.sum(np.abs(P) ** 2, axis=(1, 2))) * (1 + 1e-12) + 1e-300


def _pairs(ka: int, kb: int, K: int):
    """Index grids ``i, j`` of the coefficient pairs, and the mask ``i + j <= K``."""
    i, j = np.meshgrid(np.arange(ka), np.arange(kb), indexing="ij")
    return i, j, (i + j) <= K


class _Poly:
    """Float matrix polynomial ``sum_k P[k] t^k`` (``P`` a stack, shape ``(K + 1, m, n)``) with a
    tail ``T``: for every ``|t| <= w`` the exact quantity is within ``T`` (spectral norm) of it."""

    __slots__ = ("P", "T", "_n")

    def __init__(self, P, T):
        self.P, self.T, self._n = np.asarray(P), float(T), None

    def norms(self) -> np.ndarray:
        if self._n is None:
            self._n = _fros(self.P)
        return self._n

    def bound(self) -> float:
        """Upper bound of the spectral norm over the domain (tail included)."""
        pw = np.array(_Domain.pw[:len(self.P)])
        return float(np.dot(self.norms(), pw)) * (1 + ALLOWANCE) + self.T

    def __matmul__(self, o):
        """Product truncated at the larger degree; what is above goes to the tail by norms."""
        ka, kb = len(self.P), len(o.P)
        K = max(ka, kb) - 1
        pw = np.array(_Domain.pw)
        prod = self.P[:, None] @ o.P[None, :]                    # all coefficient pairs, batched
        out = np.zeros((K + 1, prod.shape[2], prod.shape[3]), dtype=prod.dtype)
        for i in range(ka):
            m = min(kb, K + 1 - i)
            if m > 0:
                out[i:i + m] += prod[i, :m]
        i, j, low = _pairs(ka, kb, K)
        nn = self.norms()[:, None] * o.norms()[None, :] * pw[i + j]
        terms = np.bincount((i + j)[low], minlength=K + 1)
        rnd = float(np.sum(nn[low] * np.array([_gamma(self.P.shape[2] * int(terms[k])) for k in (i + j)[low]])))
        high = float(np.sum(nn[~low]))
        ba, bb = self.bound() - self.T, o.bound() - o.T
        T = (ba * o.T + self.T * bb + self.T * o.T + high + rnd) * (1 + ALLOWANCE)
        return _Poly(out, T)


def _mats(M: TMat):
    """Float coefficient matrices of a :class:`TMat` and the Frobenius bound of everything else
    (the entrywise remainder and the balls' radii over the domain)."""
    pw = _Domain.pw
    mids, rad = [], np.array(M.R, dtype=float)
    for k, X in enumerate(M.C):
        ent = X.tolist()
        mids.append(np.array([[float(x.mid()) for x in r] for r in ent]))
        rad = rad + np.array([[float(x.rad()) for x in r] for r in ent]) * pw[k]
    return np.array(mids), rad


class TaylorLTI(Enclosure):
    """The follower over ``alpha_h in [alpha_c - w, alpha_c + w]`` as Taylor models (float
    coefficients, spectral-norm tails), with the certificates of :meth:`bound` and :meth:`stable`
    (the :class:`~verification.proofs.enclosure.Enclosure` contract).

    ``A(t) = sum_k A_k t^k + E_A`` etc. (``t = alpha_h - alpha_c``), from :func:`chain_models`.

    Parameters
    ----------
    config : hm_controller.core.controller.ControllerConfig
        Controller (constraints assumed inactive).
    loop : verification.lti.LoopParams
        Driver delay, V2V delay and actuator lag.
    alpha_lo, alpha_hi : float
        The ``alpha_h`` box [-].
    degree : int
        Degree of the Taylor models [-].
    driver_scale : (flint.arb, flint.arb) or None
        True driver's multipliers of ``q_v``, ``q_g`` [-], or ``None`` (the belief).

    Attributes
    ----------
    A, B, C, D : ndarray
        Float coefficient stacks ``X[k]`` of ``X(t) = sum_k X[k] t^k`` (shape ``(degree + 1, m, n)``).
    rA, rB, rC, rD : ndarray
        Entrywise allowances: for every ``|t| <= w`` the exact matrix lies within them of the
        polynomial (the models' remainders and their coefficients' radii).
    half_width : float
        ``w`` [-].
    speed_index : int or None
        The own-speed state of a time-headway follower (the last), else ``None``.

    Raises
    ------
    ZeroDivisionError
        If the models cannot be had on so wide a box (a divisor or the condensed Hessian not
        proven away from 0).
    """

    def __init__(self, config, loop, alpha_lo: float, alpha_hi: float, degree: int = 6, driver_scale=None):
        self.alpha_lo, self.alpha_hi = float(alpha_lo), float(alpha_hi)
        self.half_width = 0.5 * (self.alpha_hi - self.alpha_lo)
        self.degree = degree
        models = chain_models(config, loop, alpha_lo, alpha_hi, degree, driver_scale)
        self.w, self.pw = _Domain.w, _Domain.pw
        (self.A, self.rA), (self.B, self.rB), (self.C, self.rC), (self.D, self.rD) = (_mats(M) for M in models[:4])
        # complex copies once: the products with the complex resolvent then stay on the BLAS path
        self.Ac, self.Bc, self.Cc, self.Dc = (X.astype(complex) for X in (self.A, self.B, self.C, self.D))
        self.n_states = self.A[0].shape[0]
        self.speed_index = self.n_states - 1 if getattr(config.machine, "headway", 0.0) > 0 else None

    def _domain(self):
        _Domain.n, _Domain.w, _Domain.pw = self.degree, self.w, self.pw

    def _resolvent(self, z, A=None, rA=None):
        """``R(z, t) = (z I - A(t))^{-1}`` as a :class:`_Poly` (series in ``t`` and its tail), or None.

        ``R_0 = (z I - A_0)^{-1}`` (floats), ``R_k = R_0 sum_{i=1..k} A_i R_{k-i}``; with the residuals
        ``E_k = M_0 R_k - sum_i A_i R_{k-i}`` (``M_0 = z I - A_0``) and the orders above ``K``,
        ``I - M(t) R_poly(t) = eps(t)``, ``||eps|| <= sum_k ||E_k|| w^k + sum_{i+j>K} ||A_i|| ||R_j|| w^{i+j}
        + ||E_A|| ||R_poly||``, so ``||R - R_poly|| <= ||R_poly|| eps / (1 - eps)``.
        """
        A = self.Ac if A is None else A
        rA = self.rA if rA is None else rA
        n, K = A.shape[1], self.degree
        pw = np.array(self.pw)
        M0 = z * np.eye(n) - A[0]
        try:
            R0 = np.linalg.inv(M0)
        except np.linalg.LinAlgError:
            return None
        R = np.empty((K + 1, n, n), dtype=complex)
        S = np.empty((K + 1, n, n), dtype=complex)
        R[0], S[0] = R0, np.eye(n)
        for k in range(1, K + 1):
            S[k] = np.sum(A[1:k + 1] @ np.ascontiguousarray(R[k - 1::-1][:k]), axis=0)
            R[k] = R0 @ S[k]
        E = M0 @ R - S
        na, nR = _fros(A), _fros(R)
        nM0 = _fro(M0)
        i, j, low = _pairs(K + 1, K + 1, K)
        inner = np.array([float(np.sum(na[1:k + 1] * nR[k - 1::-1][:k])) for k in range(K + 1)])
        rnd = np.array([_gamma(n * (k + 1) + 1) for k in range(K + 1)]) * (nM0 * nR + inner)
        eps = float(np.dot(_fros(E) + rnd, pw[:K + 1]))
        eps += float(np.sum((na[:, None] * nR[None, :] * pw[i + j])[(~low) & (i > 0)]))
        bR = float(np.dot(nR, pw[:K + 1]))
        eps += _fro(rA) * bR
        eps *= 1 + ALLOWANCE
        if not eps < 0.5:
            return None
        return _Poly(R, bR * eps / (1.0 - eps) * (1 + ALLOWANCE))

    def response(self, theta: float):
        """``(X, Y, R)``: ``X(t) = G(exp(j theta), t)``, ``Y(t) = C R^2 B`` and ``R`` as :class:`_Poly`
        at ``z = exp(j theta)``, or None (not proven invertible)."""
        self._domain()
        z = complex(math.cos(theta), math.sin(theta))
        R = self._resolvent(z)
        if R is None:
            return None
        C = _Poly(self.Cc, _fro(self.rC))
        B = _Poly(self.Bc, _fro(self.rB))
        D = _Poly(self.Dc, _fro(self.rD))
        Z, W = C @ R, R @ B
        X = Z @ B
        X = _Poly(X.P + D.P, X.T + D.T)
        return X, Z @ W, R, Z, W

    def _bound_impl(self, theta: float, h: float):
        """Certificate of ``rho(G(exp(j theta'), alpha)) < 1`` for ``|theta' - theta| <= h`` and every
        ``alpha_h`` of the box: ``(status, rho_mid)`` as :meth:`verification.proofs.enclosure.Enclosure.bound`.

        ``G = X(t) - delta Y(t) + delta^2 Z(t) R(z', t) W(t)`` (``delta = z' - z``, resolvent identity;
        resolvents of one ``A`` commute); the affine part ``X_0 + t X_1 - j z s Y_0`` is tested at the
        four corners of the box (``lambda_min(P - G^H P G)`` is concave there), the rest is bounded by
        norms (module docstring).
        """
        out = self.response(theta)
        if out is None:
            return "open", float("nan")
        X, Y, R, Z, W = out
        X0 = X.P[0]
        rho = float(np.max(np.abs(np.linalg.eigvals(X0))))
        if rho > 1.0 + WITNESS_MARGIN:
            return "witness", rho
        sc = _balance(X0)
        Si, S = 1.0 / sc, sc
        def scale(M):                       # S^{-1} M S, exact (powers of 2); M a matrix or a stack
            return M * Si[:, None] * S[None, :]

        cond = float(np.max(sc) / np.min(sc))
        w, pw = self.w, self.pw
        z = complex(math.cos(theta), math.sin(theta))
        Xs = scale(X.P)
        Y0 = scale(Y.P[0])
        X1 = Xs[1] if len(Xs) > 1 else np.zeros_like(Xs[0])
        # remainder e (spectral norm, in the scaled coordinates: tails scaled by cond(S))
        nX = _fros(Xs)
        e = sum(nX[k] * pw[k] for k in range(2, len(nX))) + cond * X.T
        nY = _fros(scale(Y.P))
        bY = sum(x * pw[k] for k, x in enumerate(nY)) + cond * Y.T
        # z is exp(j theta) rounded: the exact point is within 1e-15 of it (|dG/dz| = ||Y||)
        e += 1e-15 * bY
        if h > 0.0:
            e += h * (sum(nY[k] * pw[k] for k in range(1, len(nY))) + cond * Y.T)
            bR = R.bound()
            if not h * bR < 0.5:
                return "open", rho
            e += 0.5 * h * h * bY + h * h * cond * Z.bound() * W.bound() * bR / (1.0 - h * bR)
        e *= 1 + ALLOWANCE
        try:
            import scipy.linalg as sla
            P = sla.solve_discrete_lyapunov(Xs[0].conj().T, np.eye(Xs[0].shape[0]))
        except (np.linalg.LinAlgError, ValueError):
            return "open", rho
        P = 0.5 * (P + P.conj().T)
        if not np.all(np.isfinite(P)) or not _lmin(P) > 0.0:
            return "open", rho
        nP = _fro(P)
        e += 4.0 * _U * (nX[0] + w * _fro(X1) + h * _fro(Y0))      # rounding of the corners' G
        lams, taus = [], []
        corners = [(s, t) for s in ((-h, h) if h > 0 else (0.0,)) for t in ((-w, w) if w > 0 else (0.0,))]
        for s, t in corners:
            G = Xs[0] + t * X1 - 1j * z * s * Y0
            nG = _fro(G)
            taus.append((2.0 * _fro(P @ G) * e + nP * e * e) * (1 + ALLOWANCE))
            Q = P - G.conj().T @ P @ G
            lams.append(_lmin(Q) - _gamma(2 * G.shape[0]) * (nP + 2.0 * nG * nG * nP))
        # lambda_min(Q_aff) is concave and ||P G_aff|| convex on the box: both extremes at corners
        if not min(lams) > max(taus):
            return "open", rho
        return "proven", rho

    def _stable_impl(self, max_intervals: int) -> bool:
        """Proof that ``rho(A(alpha)) < 1`` on the box (the cruise-speed mode left out, as
        :meth:`verification.proofs.balls.BallLTI.relative_A`).

        First a Lyapunov ``P`` of ``A_0`` with ``P - A^T P A > tau I`` at ``t = +-w`` for the affine
        part (``tau`` from the rest); else a Lyapunov certificate at the centre and no eigenvalue
        crossing the unit circle: ``z I - A(t)`` is proven invertible for every ``t`` and every ``z``
        of arcs covering the half circle (the resolvent series of :meth:`_resolvent`, and
        ``h ||R(z_i, t)|| < 1`` on ``|z - z_i| <= h``), as :func:`verification.proofs.balls.certify_stability`.
        """
        self._domain()
        A = np.array([_relative(M, self.speed_index) for M in self.A])
        rA = _relative(self.rA, self.speed_index, absolute=True)
        if self._lyapunov(A, rA, self.w):
            return True
        if not self._lyapunov(A[:1], rA, 0.0):
            return False
        Ac = A.astype(complex)

        def norm(theta):
            R = self._resolvent(complex(math.cos(theta), math.sin(theta)), Ac, rA)
            return math.inf if R is None else R.bound()
        return no_crossing(norm, max_intervals)

    def _lyapunov(self, A, rA, w) -> bool:
        """``P - A(t)^T P A(t) > 0`` for ``|t| <= w`` with the Lyapunov ``P`` of ``A_0`` (corners)."""
        import scipy.linalg as sla
        pw = self.pw if w > 0 else (1.0,) + (0.0,) * (len(A) + 1)
        try:
            P = sla.solve_discrete_lyapunov(A[0].T, np.eye(A[0].shape[0]))
        except (np.linalg.LinAlgError, ValueError):
            return False
        P = 0.5 * (P + P.T)
        if not np.all(np.isfinite(P)) or not _lmin(P) > 0.0:
            return False
        e = (sum(_fro(A[k]) * pw[k] for k in range(2, len(A))) + _fro(rA)) * (1 + ALLOWANCE)
        nP = _fro(P)
        A1 = A[1] if len(A) > 1 else np.zeros_like(A[0])
        e += 4.0 * _U * (_fro(A[0]) + w * _fro(A1))
        lams, taus = [], []
        for t in ((-w, w) if w > 0 else (0.0,)):
            M = A[0] + t * A1
            taus.append((2.0 * _fro(P @ M) * e + nP * e * e) * (1 + ALLOWANCE))
            Q = P - M.T @ P @ M
            lams.append(_lmin(Q) - _gamma(2 * M.shape[0]) * (nP + 2.0 * _fro(M) ** 2 * nP))
        return min(lams) > max(taus)


def _relative(A, speed_index, absolute: bool = False):
    """``A`` without the cruise-speed mode (:meth:`verification.proofs.balls.BallLTI.relative_A`); for
    an entrywise bound matrix (``absolute``) the column difference becomes a sum."""
    if speed_index is None:
        return A
    m = A.shape[0] - 1
    out = np.array(A[:m, :m], dtype=float)
    out[:, 0] = A[:m, 0] + A[:m, m] if absolute else A[:m, 0] - A[:m, m]
    return out


def _lmin(Q) -> float:
    """A lower bound of the smallest eigenvalue of the Hermitian float matrix ``Q``."""
    Q = 0.5 * (Q + Q.conj().T)
    lam = float(np.linalg.eigvalsh(Q)[0])
    return lam - EIG_REL * _fro(Q)


def _balance(X) -> np.ndarray:
    """Diagonal powers of two ``s`` with ``S^{-1} X S`` balanced (``S = diag(s)``)."""
    import scipy.linalg as sla
    return sla.matrix_balance(X, permute=False, separate=True)[1][0]
