"""Certificates in ball arithmetic: positive definiteness, Lyapunov and Stein inequalities, and the
arc cover that proves no eigenvalue crosses the unit circle.

Positive definiteness of a ball matrix
--------------------------------------
Every Hermitian ``Q`` of a ball matrix satisfies ``Q >= tau I`` (:func:`psd_at_least`) if, for a
shift ``s > tau`` and a floating-point Cholesky factor ``L`` of ``mid(Q) - s I``, the ball residual
``E = Q - s I - L L^H`` has ``||E||_2 < s - tau``: then ``Q = L L^H + s I + E >= (s - ||E||) I``.
Floating point only *chooses* ``s`` and ``L``; the inequality is checked in balls.

Lyapunov and Stein certificates
-------------------------------
For a fixed exact Hermitian ``P > 0`` (chosen in floating point as the solution of the discrete
Lyapunov equation of a midpoint), ``P - M^H P M > 0`` for *every* ``M`` of a ball matrix proves
``rho(M) < 1`` for each of them: for an eigenvector ``M v = l v``,
``(1 - |l|^2) v^H P v = v^H (P - M^H P M) v > 0``. This proves internal stability
(:func:`lyapunov_stable`, ``M = A``) and string stability at a frequency
(:func:`stein_ball`, ``M = G(exp(j theta))``, the far-platoon amplification of docs/conventions.md,
section 7.2). With a perturbation ``||M' - M|| <= e`` the same ``P`` still proves ``rho(M') < 1``
when ``P - M^H P M >= (2 ||P M|| e + ||P|| e^2) I``.

The arc cover
-------------
:func:`no_crossing`: if ``||(exp(j theta_i) I - A)^{-1}|| <= n_i`` for every ``A`` of an enclosure,
then ``z I - A`` is invertible for ``|z - exp(j theta_i)| <= h`` whenever ``h n_i < 1`` (Neumann
series). Arcs ``|theta - theta_i| <= h`` with ``h n_i < 1`` covering ``[0, pi]`` (and, ``A`` real,
by conjugation the whole circle) prove that no eigenvalue of any ``A`` of a connected enclosure
lies on the unit circle; with ``rho(A) < 1`` at one member (a Lyapunov certificate at the centre),
continuity of the eigenvalues gives ``rho(A) < 1`` for all of them.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from .intervals import acb_mat, arb, arb_mat, midpoint, norm_upper, to_acb

__all__ = ["psd_at_least", "lyapunov_stable", "stein_ball", "no_crossing"]


def psd_at_least(Q, Qc: np.ndarray, tau: float) -> bool:
    """Proof that every Hermitian matrix of the ball matrix ``Q`` satisfies ``Q >= tau I``.

    Parameters
    ----------
    Q : flint.acb_mat
        The ball matrix.
    Qc : ndarray, complex
        Its midpoint (floating point, used only to choose the certificate).
    tau : float
        The level (unit of ``Q``).

    Returns
    -------
    bool
        True if proven (module docstring); False says nothing.
    """
    Qc = 0.5 * (Qc + Qc.conj().T)
    lam = float(np.linalg.eigvalsh(Qc)[0])
    if not lam > tau:
        return False
    s = 0.5 * (lam + tau)
    try:
        Lf = np.linalg.cholesky(Qc - s * np.eye(Qc.shape[0]))
    except np.linalg.LinAlgError:
        return False
    Lb = to_acb(Lf)
    m = Qc.shape[0]
    E = Q - Lb * Lb.transpose().conjugate()
    for i in range(m):
        E[i, i] = E[i, i] - s
    e = arb(norm_upper(E))
    return bool(arb(s) - e > arb(tau))


def lyapunov_stable(A) -> bool:
    """Proof that ``rho(A) < 1`` for every ``A`` of the real ball matrix (``P > 0``, ``P - A^T P A > 0``).

    Parameters
    ----------
    A : flint.arb_mat
        The enclosure of the state matrix [-].

    Returns
    -------
    bool
        True if proven with the Lyapunov solution ``P`` of the midpoint; False says nothing.
    """
    Am = midpoint(A)
    try:
        P = sla.solve_discrete_lyapunov(Am.T, np.eye(Am.shape[0]))
    except (np.linalg.LinAlgError, ValueError):
        return False
    P = 0.5 * (P + P.T)
    if not np.all(np.isfinite(P)) or not psd_at_least(to_acb(P), P.astype(complex), 0.0):
        return False
    Pb = arb_mat(P.tolist())
    Q = Pb - A.transpose() * Pb * A
    return psd_at_least(acb_mat(Q), midpoint(Q).astype(complex), 0.0)


def stein_ball(G, Gc: np.ndarray):
    """The Stein data of a complex ball matrix: ``(P, P G, P - G^H P G)`` with ``P > 0`` proven.

    Parameters
    ----------
    G : flint.acb_mat
        The enclosure (e.g. of a frequency response) [-].
    Gc : ndarray, complex
        The midpoint from which ``P`` is chosen (the float Lyapunov solution of ``Gc``).

    Returns
    -------
    tuple or None
        ``(P, PG, Q)``: ``P`` the exact Hermitian float matrix (proven ``> 0``), ``PG = P G`` and
        ``Q = P - G^H P G`` as ball matrices; ``None`` if no such ``P`` could be had. ``rho(G) < 1``
        follows from ``Q > tau I`` with ``tau`` allowing for what ``G`` leaves out (module docstring).
    """
    try:
        P = sla.solve_discrete_lyapunov(Gc.conj().T, np.eye(Gc.shape[0]))
    except (np.linalg.LinAlgError, ValueError):
        return None
    P = 0.5 * (P + P.conj().T)
    if not np.all(np.isfinite(P)) or not psd_at_least(to_acb(P), P, 0.0):
        return None
    Pb = to_acb(P)
    PG = Pb * G
    return P, PG, Pb - G.transpose().conjugate() * PG


def no_crossing(resolvent_norm, max_intervals: int = 4000) -> bool:
    """True if ``z I - A`` is proven invertible on the whole unit circle (the arc cover of the
    module docstring).

    Parameters
    ----------
    resolvent_norm : callable(float) -> float
        ``resolvent_norm(theta)`` bounds ``||(exp(j theta) I - A)^{-1}||_2`` above for every ``A``
        of an enclosure (``inf`` if not proven invertible); ``theta`` [rad/sample].
    max_intervals : int
        Budget of arcs evaluated.

    Returns
    -------
    bool
        True if arcs ``|theta' - theta| <= h`` with ``h ||R|| < 1`` cover ``[0, pi]``; with ``A``
        real the whole circle follows, so no eigenvalue crosses it.
    """
    stack = [(float(a), float(b)) for a, b in zip(np.linspace(0, math.pi, 33)[:-1], np.linspace(0, math.pi, 33)[1:])]
    stack.reverse()
    count = 0
    while stack:
        a, b = stack.pop()
        count += 1
        if count > max_intervals:
            return False
        # h slightly inflated: the float centre +- h covers [a, b] (and the true pi above the float pi)
        c, h = 0.5 * (a + b), 0.5 * (b - a) * (1.0 + 1e-9) + 1e-15
        rn = resolvent_norm(c)
        if h * rn < 1.0:
            continue
        if h < 1e-9:
            return False
        # the interval needs about h rn pieces
        k = int(min(max(2, math.ceil(2 * h * rn)), 64)) if rn < math.inf else 2
        e = np.linspace(a, b, k + 1)
        stack += [(float(x), float(y)) for x, y in zip(e[:-1], e[1:])][::-1]
    return True
