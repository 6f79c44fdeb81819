"""The closed-loop follower as a chain of exact operations in generic arithmetic: Theorem 1,
the condensed Theorem 2 law and the loop of docs/simulation_loop.md, written independently of the
floating-point controller (:mod:`hm_controller.core`) and of :func:`verification.lti.follower_lti`.

What the chain computes
-----------------------
1. **Theorem 1** (the human's reaction, Eqs. (19)-(26)) by the printed 2x2 recursion, with
   ``M_{h,k} = 0`` (docs/conventions.md, section 3.1) and ``F_k`` carried as an affine map
   ``F_k = Phi_k U_m + g phi_k`` of the machine's sequence (section 3.2): the rows of Eq. (44),
   ``u_{h,k} = K_{h,k} x_k + L_k U_m + g_h^ref ell_k``;
2. **Theorem 2** without active constraints (section 4): the machine's QP condensed by
   step-by-step substitution of the shared dynamics (40) (Eq. (12), fusion Eq. (6)) into the cost
   (34), ``H = r I + sum_k X_U^T Q X_U``, ``F_p = sum_k X_U^T Q (X_p - X_ref)``, and the law
   ``U_m = -H^{-1} F_p p`` by a solve; with a time-headway machine the gap error is
   ``g_k - g0 - h s_k`` (``s_k = v_k`` predicted or ``v_1`` frozen, section 8.3);
3. the **closed loop** (driver delay line, V2V queue aligned by ``shift_plan``, fusion Eq. (6),
   actuator lag ``a(k+1) = (1 - beta) a(k) + beta u(k)``) as the matrices ``(A, B, C, D)`` of the
   realisation of :func:`verification.lti.follower_lti` (same state, input and output order).

The parameter vector ``p = [dv, g, v, g_h^ref, g_m^ref, a^p_1..a^p_n]`` is that of
:mod:`hm_controller.core.gmpc`.

The arithmetic is generic: ``alpha_h`` may be an arb ball, a forward derivative (:class:`Dual`,
for the mean-value form of :mod:`verification.proofs.balls`) or a Taylor model
(:class:`verification.proofs.taylor.TM`, which names its matrix class in ``MATRIX``); every other
input is an exact arb ball of a binary64 parameter. :func:`follower_chain` returns the matrices in
the matrix class of ``alpha_h``.
"""

from __future__ import annotations

from .intervals import arb, arb_mat

__all__ = ["Dual", "follower_chain"]

#: Layout of the parameter vector p (Theorem 2, :mod:`hm_controller.core.gmpc`).
_P_DV, _P_GAP, _P_V, _P_GH, _P_GM, _P_AP = 0, 1, 2, 3, 4, 5


class Dual:
    """``v + d eps`` with arb parts (forward-mode derivative in ``alpha_h``, for the mean-value form)."""

    __slots__ = ("v", "d")

    def __init__(self, v, d=0):
        self.v, self.d = v, d

    @staticmethod
    def _vd(o):
        return (o.v, o.d) if isinstance(o, Dual) else (o, 0)

    def __add__(self, o):
        v, d = self._vd(o)
        return Dual(self.v + v, self.d + d)

    __radd__ = __add__

    def __sub__(self, o):
        v, d = self._vd(o)
        return Dual(self.v - v, self.d - d)

    def __rsub__(self, o):
        v, d = self._vd(o)
        return Dual(v - self.v, d - self.d)

    def __neg__(self):
        return Dual(-self.v, -self.d)

    def __mul__(self, o):
        v, d = self._vd(o)
        return Dual(self.v * v, self.d * v + self.v * d)

    __rmul__ = __mul__

    def __truediv__(self, o):
        v, d = self._vd(o)
        q = self.v / v
        return Dual(q, (self.d - q * d) / v)

    def __rtruediv__(self, o):
        v, d = self._vd(o)
        q = v / self.v
        return Dual(q, (d - q * self.d) / self.v)


def _val(x):
    return x.v if isinstance(x, Dual) else arb(x)


def _der(x):
    return x.d if isinstance(x, Dual) else arb(0)


class _DMat:
    """A matrix and its derivative in ``alpha_h``, both arb_mat."""

    __slots__ = ("V", "D")

    def __init__(self, V, D):
        self.V, self.D = V, D

    @classmethod
    def of(cls, rows):
        return cls(arb_mat([[_val(x) for x in r] for r in rows]), arb_mat([[_der(x) for x in r] for r in rows]))

    def __mul__(self, o):
        return _DMat(self.V * o.V, self.D * o.V + self.V * o.D)

    def __add__(self, o):
        return _DMat(self.V + o.V, self.D + o.D)

    def T(self):
        return _DMat(self.V.transpose(), self.D.transpose())

    def solve_neg(self, F):
        """``X = -self^{-1} F`` and ``X' = -self^{-1} (F' + self' X)``."""
        X = -self.V.solve(F.V)
        return _DMat(X, -self.V.solve(F.D + self.D * X))

    def tolist(self):
        return [[Dual(v, d) for v, d in zip(rv, rd)] for rv, rd in zip(self.V.tolist(), self.D.tolist())]

# --- 1. Theorem 1 in balls -------------------------------------------------------------------

def _reaction(dt, alpha, qv, qg, r, qvK, qgK, n):
    """Theorem 1, Eqs. (19)-(26), printed 2x2 form, in arb: ``K_h`` (n, 2), ``L`` (n, n), ``ell`` (n,).

    ``A = [[1, 0], [dt, 1]]``, ``B = [-dt, 0]^T`` (Eq. (12)), ``B_h = alpha B``, ``B_m = (1 - alpha) B``.
    """
    bh = -dt * alpha
    bm = -dt * (1 - alpha)
    d00, d01, d11 = qvK, arb(0), qgK                 # D_K = Q_{h,K}
    Phi0 = [arb(0)] * n                              # dv-row and gap-row of Phi_{k+1} (F = Phi U + g phi)
    Phi1 = [arb(0)] * n
    phi0, phi1 = arb(0), -qgK                        # F_K = -Q_K x_ref, x_ref = [0, g_h^ref]
    K_h, L, ell = [None] * n, [None] * n, [None] * n
    for i in range(n - 1, -1, -1):
        H = 1 / (r + bh * bh * d00)                          # Eq. (19)
        w0, w1 = d00 + dt * d01, d01                         # first row of D A
        k0, k1 = -H * bh * w0, -H * bh * w1                  # Eq. (20)
        P = -H * bh * d00 * bm                               # Eq. (21)
        t = -H * bh                                          # T_k = -H B_h^T = [t, 0] (Eq. (47))
        # Eq. (18): u_h = K x + P u_m + T F_{k+1}; F_{k+1} = Phi_{k+1} U + g phi_{k+1}
        row = [t * v for v in Phi0]
        row[i] = row[i] + P
        K_h[i], L[i], ell[i] = (k0, k1), row, t * phi0
        # N = A + B_h K = [[1 + bh k0, bh k1], [dt, 1]] (Eq. (23))
        n00, n01, n10, n11 = 1 + bh * k0, bh * k1, arb(dt), arb(1)
        # Eq. (26) with M = 0: Phi_k = N^T (Phi_{k+1} + D_{k+1} B_m e_k^T), phi_k = -Q e_g + N^T phi_{k+1}
        g0, g1 = list(Phi0), list(Phi1)
        g0[i] = g0[i] + d00 * bm
        g1[i] = g1[i] + d01 * bm
        Phi0 = [n00 * a + n10 * b for a, b in zip(g0, g1)]
        Phi1 = [n01 * a + n11 * b for a, b in zip(g0, g1)]
        phi0, phi1 = n00 * phi0 + n10 * phi1, -qg + n01 * phi0 + n11 * phi1
        # Eq. (25): D_k = Q + R K^T K + N^T D_{k+1} N
        a00 = d00 * n00 + d01 * n10
        a01 = d00 * n01 + d01 * n11
        a10 = d01 * n00 + d11 * n10
        a11 = d01 * n01 + d11 * n11
        d00, d01, d11 = (qv + r * k0 * k0 + n00 * a00 + n10 * a10,
                         r * k0 * k1 + n00 * a01 + n10 * a11,
                         qg + r * k1 * k1 + n01 * a01 + n11 * a11)
    return K_h, L, ell


# --- 2. Theorem 2 (unconstrained) in balls ---------------------------------------------------

def _condensed(dt, alpha, K_h, L, ell, mq, n, headway=None, mat=None):
    """Condensed machine QP by step-by-step substitution of (40) and the law ``U_m = gain p``.

    Returns ``(gain, Uh)``: ``gain`` (n, 5+n) arb_mat and ``Uh`` the rows of Eq. (44) over
    ``[U; p]`` (list of n lists of ``2n + 5`` arb). ``mq = (q_v, q_g, q_vK, q_gK, r)`` machine.
    ``headway = (h, form)``: the machine's gap error ``g_k - g0 - h s_k`` with ``s_k = v_k``
    (``"predicted"``) or ``v_1`` (``"frozen"``) (docs/conventions.md, section 8.3).
    """
    mat = _DMat if mat is None else mat
    npar = _P_AP + n
    nz = n + npar
    zero = arb(0)
    # x_k over z = [U; p] as two lists (dv-row, gap-row) of nz arb
    xv = [zero] * nz
    xg = [zero] * nz
    xv[n + _P_DV] = arb(1)
    xg[n + _P_GAP] = arb(1)
    xs = [zero] * nz                                         # own speed v_k, v_1 = p[P_V]
    xs[n + _P_V] = arb(1)
    rows_dv, rows_g, rows_v, Uh = [], [], [], []
    for i in range(n):
        k0, k1 = K_h[i]
        uh = [k0 * a + k1 * b for a, b in zip(xv, xg)]       # Eq. (44): u_h = K x + L U + g_h ell
        for j in range(n):
            uh[j] = uh[j] + L[i][j]
        uh[n + _P_GH] = uh[n + _P_GH] + ell[i]
        Uh.append(uh)
        u = [alpha * a for a in uh]                          # Eq. (6)
        u[i] = u[i] + (1 - alpha)
        # Eq. (12)/(40): dv' = dv - dt u + dt a^p, g' = g + dt dv
        nxv = [a - dt * b for a, b in zip(xv, u)]
        nxv[n + _P_AP + i] = nxv[n + _P_AP + i] + dt
        nxg = [a + dt * b for a, b in zip(xg, xv)]
        xs = [a + dt * b for a, b in zip(xs, u)]             # v_{k+1} = v_k + dt u_k (Eq. (12))
        xv, xg = nxv, nxg
        rows_dv.append(xv)
        rows_g.append(xg)
        rows_v.append(xs)
    qv, qg, qvK, qgK, r = mq
    # cost (34), (38)-(39) on x_2..x_K: H = r I + sum X_U^T Q X_U, Fp = sum X_U^T Q (X_p - X_ref)
    wv = [qv] * (n - 1) + [qvK]
    wg = [qg] * (n - 1) + [qgK]
    if headway is not None and headway[0] > 0:
        h = arb(headway[0])
        if headway[1] == "frozen":
            rows_g = [list(r_) for r_ in rows_g]
            for r_ in rows_g:
                r_[n + _P_V] = r_[n + _P_V] - h
        else:
            rows_g = [[a - h * b for a, b in zip(rg, rv)] for rg, rv in zip(rows_g, rows_v)]
    Zu = mat.of([r_[:n] for r_ in rows_dv] + [r_[:n] for r_ in rows_g])          # (2n, n)
    Zp_rows = [r_[n:] for r_ in rows_dv] + [list(r_[n:]) for r_ in rows_g]
    for k in range(n):
        Zp_rows[n + k][_P_GM] = Zp_rows[n + k][_P_GM] - 1                       # g - g_m^ref
    Zp = mat.of(Zp_rows)
    Wd = [[zero] * (2 * n) for _ in range(2 * n)]
    for k in range(n):
        Wd[k][k] = wv[k]
        Wd[n + k][n + k] = wg[k]
    W = mat.of(Wd)
    ZuT = Zu.T()
    H = ZuT * W * Zu
    for k in range(n):
        H.V[k, k] = H.V[k, k] + r
    gain = H.solve_neg(ZuT * W * Zp)
    return gain, Uh


def _weights_balls(w, scale_v=None, scale_g=None):
    """``(q_v, q_g, r, q_vK, q_gK)`` of :class:`~hm_controller.core.params.Weights` as arb, ``q_v`` and
    ``q_g`` (running and terminal) multiplied by the balls ``scale_v``, ``scale_g``."""
    sv = arb(1) if scale_v is None else scale_v
    sg = arb(1) if scale_g is None else scale_g
    qvK = w.q_v if w.q_v_terminal is None else w.q_v_terminal
    qgK = w.q_g if w.q_g_terminal is None else w.q_g_terminal
    return arb(w.q_v) * sv, arb(w.q_g) * sg, arb(w.r), arb(qvK) * sv, arb(qgK) * sg


def follower_chain(config, alpha, loop, driver_scale=None):
    """The follower's ``(A, B, C, D)`` and the Theorem 2 gain for ``alpha_h`` in generic arithmetic.

    Items 1-3 of the module docstring, in this order.

    Parameters
    ----------
    config : hm_controller.core.controller.ControllerConfig
        Controller (its constraints are assumed inactive).
    alpha : Dual or verification.proofs.taylor.TM
        ``alpha_h`` [-]: a :class:`Dual` (value and derivative balls) or a Taylor model.
    loop : verification.lti.LoopParams
        Driver delay [steps], V2V delay [steps], actuator lag [s].
    driver_scale : (flint.arb, flint.arb) or None
        The true driver (docs/conventions.md, section 8.1): multipliers of the belief's ``q_v``
        and ``q_g`` [-]; the driver commands the first element of its own Theorem 1 reaction to
        the machine's plan. ``None``: the driver is the machine's belief.

    Returns
    -------
    tuple
        ``(A, B, C, D, gain)`` in the matrix class of ``alpha`` (value and derivative for a
        :class:`Dual`; :class:`verification.proofs.taylor.TMat` for a Taylor model); ``gain``
        (n, 5+n) is the law ``U_m = gain @ p``.
    """
    n = config.horizon - 1
    dt = arb(config.dt)
    hw = _weights_balls(config.human)
    mw = config.machine
    mq = (arb(mw.q_v), arb(mw.q_g), arb(mw.q_v if mw.q_v_terminal is None else mw.q_v_terminal),
          arb(mw.q_g if mw.q_g_terminal is None else mw.q_g_terminal), arb(mw.r))
    K_h, L, ell = _reaction(dt, alpha, hw[0], hw[1], hw[2], hw[3], hw[4], n)
    hw_m = (getattr(mw, "headway", 0.0), getattr(mw, "headway_form", "frozen"))
    mat = getattr(alpha, "MATRIX", _DMat)           # a Taylor-model alpha names its matrix class
    gain, Uh = _condensed(dt, alpha, K_h, L, ell, mq, n, hw_m, mat)
    G = gain.tolist()
    # rows over p: u_m = gain[0]; u_h,k (Eq. (44)); plan u_k = alpha u_h,k + (1 - alpha) u_m,k (Eq. (6))
    rows_uh = (mat.of([uh[:n] for uh in Uh]) * gain + mat.of([uh[n:] for uh in Uh])).tolist()
    rows_plan = [[alpha * a + (1 - alpha) * b for a, b in zip(rows_uh[k], G[k])] for k in range(n)]
    if driver_scale is None:
        row_drv = rows_uh[0]
    else:
        dw = _weights_balls(config.human, *driver_scale)
        Kd, Ld, _ = _reaction(dt, alpha, dw[0], dw[1], dw[2], dw[3], dw[4], n)
        row_drv = (mat.of([Ld[0]]) * gain).tolist()[0]
        row_drv[_P_DV] = row_drv[_P_DV] + Kd[0][0]
        row_drv[_P_GAP] = row_drv[_P_GAP] + Kd[0][1]
    return _assemble(config.dt, alpha, loop, n, G[0], row_drv, rows_plan, hw_m[0] > 0, mat) + (gain,)


def _assemble(dt_f, alpha, loop, n, row_um, row_drv, rows_plan, with_speed=False, mat=None):
    """``(A, B, C, D)`` of docs/simulation_loop.md from the closed-loop rows over ``p`` (balls).

    State ``[dv, g, a, h_1..h_r, P^(1)..P^(d)]``, input ``[P_{i-1} (n), a_{i-1}]``, output
    ``[P_i (n), a_i]`` as in :mod:`verification.lti`; with a time-headway machine the own speed
    ``v`` is the last state (``v(k+1) = v(k) + dt a(k+1)``) and feeds the column ``P_V`` of ``p``;
    without it that column is not used (the constant-spacing law does not depend on the speed).
    """
    mat = _DMat if mat is None else mat
    r, d, tau = loop.driver_delay, loop.v2v_delay, loop.tau_a
    dt = arb(dt_f)
    beta = arb(1) if tau == 0.0 else dt / arb(tau)
    ns = 3 + r + d * n + (1 if with_speed else 0)
    nw = n + 1
    nz = ns + nw
    I_DV, I_G, I_A, I_H, I_P, I_W, I_AIN = 0, 1, 2, 3, 3 + r, ns, ns + n
    I_V = 3 + r + d * n
    zero = arb(0)
    # column of z = [s, w] holding preview element j (shift_plan by d, hold last)
    src = I_W if d == 0 else I_P + (d - 1) * n
    prev_col = [src + min(j + d, n - 1) for j in range(n)]

    def over_z(row):
        out = [zero] * nz
        out[I_DV] = row[_P_DV]
        out[I_G] = row[_P_GAP]
        if with_speed:
            out[I_V] = row[_P_V]
        for j in range(n):
            c = prev_col[j]
            out[c] = out[c] + row[_P_AP + j]
        return out

    z_um = over_z(row_um)
    z_uh = over_z(row_drv)
    if r == 0:
        z_drv = z_uh
    else:
        z_drv = [zero] * nz
        z_drv[I_H + r - 1] = arb(1)
    z_u = [alpha * a + (1 - alpha) * b for a, b in zip(z_drv, z_um)]
    z_an = [beta * v for v in z_u]
    z_an[I_A] = z_an[I_A] + (1 - beta)
    N = [[zero] * nz for _ in range(ns)]
    N[I_DV] = [-dt * v for v in z_an]
    N[I_DV][I_DV] = N[I_DV][I_DV] + 1
    N[I_DV][I_AIN] = N[I_DV][I_AIN] + dt
    N[I_G][I_G] = arb(1)
    N[I_G][I_DV] = dt
    N[I_A] = list(z_an)
    if r:
        N[I_H] = list(z_uh)
        for j in range(1, r):
            N[I_H + j][I_H + j - 1] = arb(1)
    for j in range(d):
        for k in range(n):
            N[I_P + j * n + k][(I_W if j == 0 else I_P + (j - 1) * n) + k] = arb(1)
    if with_speed:
        N[I_V] = [dt * v for v in z_an]
        N[I_V][I_V] = N[I_V][I_V] + 1
    Y = [over_z(rp) for rp in rows_plan] + [z_an]
    return (mat.of([row[:ns] for row in N]), mat.of([row[ns:] for row in N]),
            mat.of([row[:ns] for row in Y]), mat.of([row[ns:] for row in Y]))
