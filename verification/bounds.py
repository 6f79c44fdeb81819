"""Critical authority ``alpha*`` by bisection, with the certificates that make it a proof.

Criteria (for the follower ``G`` of :mod:`verification.lti`, measures of
:mod:`verification.frequency`):

* ``"theta0"``: far-platoon amplification at one frequency, ``rho(G(exp(j theta0))) <= 1``
  (theta0: the Case 2 excitation);
* ``"band"``: ``rho(G(exp(j theta))) <= 1`` for every ``theta`` in the band ``(0, pi]``;
* ``"scalar"``: the classical criterion ``|T(exp(j theta0))| <= 1`` of the ideal-preview scalar
  acceleration transfer (:mod:`verification.frequency`), for comparison with the literature;
* the strict bound ``||G||_inf <= 1`` is reported by :func:`hinf_norm` (slycot ``ab13dd``).

``alpha*`` is the largest ``alpha_h`` such that every ``alpha`` of the scan grid up to it
satisfies the criterion; the first failing grid interval is bisected to ``tol``. What is proven
(and stated in the result) is: the criterion holds at ``alpha_lo`` and fails at ``alpha_hi``,
``alpha_hi - alpha_lo <= tol``. Between scan points in ``alpha`` nothing is claimed.

Certificates
------------
*At one frequency* (Stein inertia): for ``M = G(z)/level`` solve the Stein equation
``M^H P M - P + I = 0`` and form ``Q = P - M^H P M`` in floating point. If ``Q > 0`` (its smallest
eigenvalue exceeds the rounding bound ``FP_SAFETY eps (n+1) ||P|| (1 + ||M||^2)``) and no
eigenvalue of the Hermitian ``P`` lies within that bound of 0, then by the inertia theorem of
Stein (Taussky 1964; Wimmer 1973) ``M`` has no eigenvalue on the unit circle and the number of its
eigenvalues outside equals the number of negative eigenvalues of ``P``: ``P > 0`` proves
``rho(G(z)) < level``, a negative eigenvalue proves ``rho(G(z)) > level`` (a witness). Unlike an
eigenvalue error bound, this does not suffer from the defective (Jordan) structure that the plan
shift gives ``G``.

*On a frequency interval* (:func:`band_certificate`): for ``theta`` within ``h/2`` of a grid point
``theta_i``, ``|z - z_i| <= delta = 2 sin(h/4)``. With ``R_i = (z_i I - A)^{-1}`` and the resolvent
identity ``R(z) = R_i (I + (z - z_i) R_i)^{-1}``,

    ``||G(z) - G(z_i)||_2 <= eps_i = delta ||C R_i||_2 ||R_i B||_2 / (1 - delta ||R_i||_2)``

(when ``delta ||R_i|| < 1``). For ``sigma``: ``sigma_max(G(z)) <= sigma_max(G(z_i)) + eps_i``
(Weyl). For ``rho``: with ``P_i > 0`` from the Stein certificate at ``z_i`` and ``E = (G(z) -
G(z_i))/level``, ``P_i - (M_i+E)^H P_i (M_i+E) >= Q_i - (2 ||P_i M_i|| e + ||P_i|| e^2) I`` with
``e = eps_i/level``: if that is positive, ``P_i`` is a Lyapunov certificate of ``rho(G(z)) < level``
for every ``z`` of the interval. An interval that is not certified is split in two until it is
certified, a grid point is a witness, or the budget is spent. Frequency responses and the norms
are evaluated in floating point (no interval arithmetic): every margin includes the rounding bound
above plus ``FP_MARGIN``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass, field

import control
import numpy as np
import scipy.linalg as sla

from hm_controller.core.controller import ControllerConfig
from hm_controller.validation import ParameterError, check_range

from .frequency import default_grid, measures, response_at
from .lti import LoopParams, follower_lti

__all__ = ["AlphaStar", "BandCertificate", "stein_certificate", "rho_at", "band_sup", "band_certificate", "alpha_star",
           "hinf_norm", "FP_MARGIN", "FP_SAFETY"]

log = logging.getLogger(__name__)

#: Absolute margin added to every floating-point evaluated bound [-].
FP_MARGIN = 1e-9
#: Safety factor on the floating-point error estimate of a computed eigenvalue.
FP_SAFETY = 100.0
_EPS = np.finfo(float).eps
#: Criteria of :func:`alpha_star`.
CRITERIA = ("theta0", "band", "scalar")


def stein_certificate(G: np.ndarray, level: float = 1.0) -> dict:
    """Stein-inertia certificate of ``rho(G) < level`` or ``rho(G) > level`` (module docstring).

    Parameters
    ----------
    G : ndarray (m, m), complex
        Frequency response at one frequency [-].
    level : float
        Level [-], > 0.

    Returns
    -------
    dict
        ``valid`` (the inertia theorem applies within the rounding bound), ``n_outside`` (number of
        eigenvalues of ``G`` with modulus > level), ``q_min`` (smallest eigenvalue of ``Q``),
        ``p_norm`` (``||P||``), ``pm_norm`` (``||P M||``), ``fp_bound``, and ``P``/``Q`` eigen-data.
    """
    M = np.asarray(G, complex) / level
    m = M.shape[0]
    P = sla.solve_discrete_lyapunov(M.conj().T, np.eye(m))
    P = 0.5 * (P + P.conj().T)
    Q = P - M.conj().T @ P @ M
    Q = 0.5 * (Q + Q.conj().T)
    lp = np.linalg.eigvalsh(P)
    q_min = float(np.linalg.eigvalsh(Q)[0])
    p_norm = float(np.max(np.abs(lp)))
    m_norm = float(np.linalg.norm(M, 2))
    fp = FP_SAFETY * _EPS * (m + 1) * p_norm * (1.0 + m_norm ** 2) + FP_MARGIN
    valid = bool(q_min > fp and np.min(np.abs(lp)) > fp)
    return {"valid": valid, "n_outside": int(np.sum(lp < 0)), "q_min": q_min, "p_norm": p_norm,
            "pm_norm": float(np.linalg.norm(P @ M, 2)), "fp_bound": float(fp),
            "p_min": float(lp[0])}


def rho_at(sys, theta: float, level: float = 1.0):
    """Spectral radius of ``G(exp(j theta))`` [-] and its Stein certificate against ``level``.

    Parameters
    ----------
    sys : FollowerLTI
        The follower.
    theta : float
        Normalised frequency [rad/sample] in ``[0, pi]``.
    level : float
        Level [-] of the certificate.

    Returns
    -------
    (rho, certificate) : (float, dict)
        ``certificate["proven"]`` says whether the side of ``level`` on which ``rho`` lies is proven.
    """
    G = response_at(sys, [theta])[0]
    rho = float(np.max(np.abs(np.linalg.eigvals(G))))
    cert = stein_certificate(G, level)
    cert["proven"] = bool(cert["valid"] and (cert["n_outside"] > 0) == (rho > level))
    return rho, cert


def band_sup(sys, grid=None, refine: int = 3, rho=None):
    """``sup_theta rho(G)`` over the band, by a grid and golden-section refinement of its peaks.

    Parameters
    ----------
    sys : FollowerLTI
    grid : array_like, optional
        Frequencies [rad/sample]; default :func:`~verification.frequency.default_grid` (400).
    refine : int
        Number of highest local maxima refined.
    rho : array_like, optional
        ``rho`` on ``grid`` if already computed.

    Returns
    -------
    (rho_max, theta_max) : (float, float)
        The largest spectral radius found [-] and where [rad/sample] (a sample: a lower bound of
        the supremum; see :func:`band_certificate` for the upper bound).
    """
    th = default_grid(400) if grid is None else np.asarray(grid, float)
    if rho is None:
        th = th[th > 0]
        rho = np.max(np.abs(np.linalg.eigvals(response_at(sys, th))), axis=1)
    rho = np.asarray(rho, float)
    peaks = [i for i in range(th.size)
             if (i == 0 or rho[i] >= rho[i - 1]) and (i == th.size - 1 or rho[i] >= rho[i + 1])]
    peaks = sorted(peaks, key=lambda i: -rho[i])[:refine]
    best, where = float(rho.max()), float(th[rho.argmax()])
    gr = (np.sqrt(5.0) - 1.0) / 2.0
    f = lambda t: float(np.max(np.abs(np.linalg.eigvals(response_at(sys, [t])[0]))))  # noqa: E731
    for i in peaks:
        a, b = th[max(i - 1, 0)], th[min(i + 1, th.size - 1)]
        c, d = b - gr * (b - a), a + gr * (b - a)
        fc, fd = f(c), f(d)
        for _ in range(30):
            if fc > fd:
                b, d, fd = d, c, fc
                c = b - gr * (b - a)
                fc = f(c)
            else:
                a, c, fc = c, d, fd
                d = a + gr * (b - a)
                fd = f(d)
        for t, v in ((c, fc), (d, fd)):
            if v > best:
                best, where = v, float(t)
    return best, where


@dataclass(frozen=True)
class BandCertificate:
    """Outcome of :func:`band_certificate` on ``[theta_lo, theta_hi]``.

    Attributes
    ----------
    status : str
        ``"certified"`` (``quantity <= level`` proven on the whole interval), ``"violated"`` (a
        witness was found) or ``"undecided"`` (budget spent).
    quantity : str
        ``"rho"`` (spectral radius) or ``"sigma"`` (largest singular value).
    level : float
        The level [-] certified against.
    theta_lo, theta_hi : float
        The interval [rad/sample].
    max_sampled : float
        Largest value at an evaluation point [-].
    witness_theta : float or None
        A frequency [rad/sample] with value ``> level`` (violated).
    evaluations : int
        Number of frequency points evaluated.
    """

    status: str
    quantity: str
    level: float
    theta_lo: float
    theta_hi: float
    max_sampled: float
    witness_theta: float | None
    evaluations: int

    def to_dict(self) -> dict:
        """JSON-ready mapping."""
        return asdict(self)


def _interval_bounds(sys, centres, halfwidths, quantity, level):
    """Values at the centres, witness flags and certified flags of the intervals (module doc)."""
    z = np.exp(1j * centres)
    ns = sys.nstates
    M = z[:, None, None] * np.eye(ns)[None] - sys.A[None]
    R = np.linalg.inv(M)
    CR = np.einsum("ij,njk->nik", sys.C, R)
    RB = np.einsum("nij,jk->nik", R, sys.B)
    G = np.einsum("nij,jk->nik", CR, sys.B) + sys.D[None]
    r = np.linalg.norm(R, 2, axis=(1, 2))
    delta = 2.0 * np.sin(halfwidths / 2.0)
    ok = delta * r < 1.0
    eps = np.where(ok, delta * np.linalg.norm(CR, 2, axis=(1, 2)) * np.linalg.norm(RB, 2, axis=(1, 2))
                   / np.where(ok, 1.0 - delta * r, 1.0), np.inf)
    sig = np.linalg.norm(G, 2, axis=(1, 2))
    fp = FP_SAFETY * _EPS * np.linalg.cond(M) * np.maximum(sig, 1.0) + FP_MARGIN
    if quantity == "sigma":
        return sig, sig - fp > level, sig + eps + fp <= level
    rho = np.max(np.abs(np.linalg.eigvals(G)), axis=1)
    witness = np.zeros(z.size, bool)
    done = sig + eps + fp <= level
    for i in range(z.size):
        if done[i] and rho[i] <= level:
            continue
        c = stein_certificate(G[i], level)
        if not c["valid"]:
            continue
        if c["n_outside"] > 0:
            witness[i] = True
        else:
            e = (eps[i] + fp[i]) / level
            done[i] = bool(c["q_min"] - 2.0 * c["pm_norm"] * e - c["p_norm"] * e * e > c["fp_bound"])
    return rho, witness, done


def band_certificate(sys, level: float = 1.0, theta_lo: float = 1e-3, theta_hi: float = np.pi,
                     quantity: str = "rho", n0: int = 256, max_evaluations: int = 20000) -> BandCertificate:
    """Prove ``quantity(G(exp(j theta))) <= level`` on ``[theta_lo, theta_hi]``, or find a witness.

    Branch and bound on frequency intervals with the perturbation bound of the module docstring.

    Parameters
    ----------
    sys : FollowerLTI
    level : float
        Level [-].
    theta_lo, theta_hi : float
        Band [rad/sample], ``0 <= theta_lo < theta_hi <= pi``.
    quantity : str
        ``"rho"`` or ``"sigma"``.
    n0 : int
        Initial number of intervals (log-spaced edges below 0.05 rad/sample).
    max_evaluations : int
        Budget of frequency evaluations.
    """
    if quantity not in ("rho", "sigma"):
        raise ParameterError(f"quantity must be 'rho' or 'sigma', got {quantity!r}")
    theta_hi = check_range("theta_hi", theta_hi, 0.0, np.pi)
    theta_lo = check_range("theta_lo", theta_lo, 0.0, theta_hi, hi_open=True)
    edges = np.unique(np.clip(np.concatenate([default_grid(n0, max(theta_lo, 1e-9)), [theta_lo, theta_hi]]),
                              theta_lo, theta_hi))
    lo, hi = edges[:-1], edges[1:]
    n_eval, max_sampled = 0, -np.inf
    while lo.size:
        if n_eval + lo.size > max_evaluations:
            return BandCertificate("undecided", quantity, level, theta_lo, theta_hi, float(max_sampled),
                                   None, n_eval)
        c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
        val, bad, done = _interval_bounds(sys, c, h, quantity, level)
        n_eval += lo.size
        max_sampled = max(max_sampled, float(val.max()))
        if np.any(bad):
            i = int(np.argmax(np.where(bad, val, -np.inf)))
            return BandCertificate("violated", quantity, level, theta_lo, theta_hi,
                                   float(max_sampled), float(c[i]), n_eval)
        keep = ~done
        lo, hi, c = lo[keep], hi[keep], c[keep]
        lo, hi = np.concatenate([lo, c]), np.concatenate([c, hi])
    return BandCertificate("certified", quantity, level, theta_lo, theta_hi, float(max_sampled), None, n_eval)


def hinf_norm(sys):
    """H-infinity norm of ``G`` (the strict bound) by slycot's ``ab13dd`` via :func:`control.linfnorm`.

    ``ab13dd`` (Bruinsma-Steinbuch / Boyd-Balakrishnan level-set algorithm) returns the norm to a
    relative tolerance (python-control's default ``tol = 1e-10``).

    Returns
    -------
    (norm, theta_peak) : (float, float)
        ``sup_theta sigma_max(G)`` [-] and the peak frequency [rad/sample].
    """
    gpeak, fpeak = control.linfnorm(sys.statespace(), tol=1e-10)
    return float(gpeak), float(fpeak) * sys.dt


@dataclass(frozen=True)
class AlphaStar:
    """Result of :func:`alpha_star`.

    Attributes
    ----------
    criterion : str
        ``"theta0"`` or ``"band"``.
    value : float or None
        ``alpha*`` [-]: the largest ``alpha_h`` with the criterion proven (``alpha_lo``); ``None`` if
        it already fails at ``alpha_h = 0``; 1 if it holds on the whole scan.
    alpha_lo, alpha_hi : float or None
        Bracket [-]: criterion holds at ``alpha_lo``, fails at ``alpha_hi`` (``None``: no failure).
    amplification_lo, amplification_hi : float or None
        The criterion's value [-] at the bracket ends.
    witness_theta : float or None
        Frequency of the failure at ``alpha_hi`` [rad/sample].
    certificate : dict
        What proves the bracket (see the module docstring).
    tol : float
        Bracket width [-].
    evaluations : int
        Number of ``alpha`` evaluated.
    seconds : float
        Wall time [s].
    scan : list of (alpha, value)
        The scan grid's values.
    """

    criterion: str
    value: float | None
    alpha_lo: float | None
    alpha_hi: float | None
    amplification_lo: float | None
    amplification_hi: float | None
    witness_theta: float | None
    certificate: dict
    tol: float
    evaluations: int
    seconds: float
    scan: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """JSON-ready mapping."""
        return asdict(self)


def alpha_star(config: ControllerConfig, loop: LoopParams, criterion: str = "theta0", theta0: float | None = None,
               tol: float = 1e-3, scan_step: float = 0.05, theta_lo: float = 1e-3,
               certify: bool = True) -> AlphaStar:
    """Largest ``alpha_h`` with far-platoon amplification ``<= 1`` (at ``theta0`` or over the band).

    Parameters
    ----------
    config : ControllerConfig
        Controller (constraints assumed inactive).
    loop : LoopParams
        Driver delay, V2V delay and actuator lag.
    criterion : str
        ``"theta0"`` (``rho`` at one frequency), ``"band"`` (``rho`` over ``(0, pi]``) or
        ``"scalar"`` (``|T|`` of the ideal-preview scalar transfer at ``theta0``, the classical
        criterion, for comparison).
    theta0 : float
        Excitation frequency [rad/sample] (``"theta0"``, ``"scalar"``).
    tol : float
        Bisection tolerance on ``alpha`` [-].
    scan_step : float
        Step [-] of the scan grid that brackets the first failure.
    theta_lo : float
        Lower edge [rad/sample] of the band certified by :func:`band_certificate` at ``alpha_lo``
        (``"band"``); below it the sampled supremum is reported, not a proof.
    certify : bool
        Run :func:`band_certificate` at ``alpha_lo`` (``"band"``).
    """
    if criterion not in CRITERIA:
        raise ParameterError(f"criterion must be one of {', '.join(CRITERIA)}, got {criterion!r}")
    if criterion in ("theta0", "scalar"):
        theta0 = check_range("theta0", theta0, 0.0, np.pi, lo_open=True)
    tol = check_range("tol", tol, 0.0, 1.0, lo_open=True)
    scan_step = check_range("scan_step", scan_step, tol, 1.0)
    t0 = time.perf_counter()
    n_eval = 0
    info: dict = {}

    def evaluate(a: float):
        nonlocal n_eval
        n_eval += 1
        sys = follower_lti(config, a, loop)
        if criterion == "scalar":
            T = measures(sys, [theta0]).T_ideal[0]
            rho, c = float(abs(T)), stein_certificate(np.array([[T]]))
            c["proven"] = bool(c["valid"] and (c["n_outside"] > 0) == (rho > 1.0))
            info[a] = {"theta": theta0, "stein": c, "stable_poles": sys.is_stable()}
            return rho, theta0
        where = theta0 if criterion == "theta0" else band_sup(sys)[1]
        rho, c = rho_at(sys, where)
        info[a] = {"theta": where, "stein": c, "stable_poles": sys.is_stable()}
        return rho, where

    grid = np.unique(np.append(np.arange(0.0, 1.0, scan_step), 1.0))
    scan = []
    lo = hi = None
    lo_val = hi_val = hi_theta = None
    for a in grid:
        val, where = evaluate(float(a))
        scan.append((float(a), float(val)))
        if val <= 1.0:
            lo, lo_val = float(a), float(val)
        else:
            hi, hi_val, hi_theta = float(a), float(val), float(where)
            break
    if hi is not None and lo is not None:
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            val, where = evaluate(mid)
            if val <= 1.0:
                lo, lo_val = mid, float(val)
            else:
                hi, hi_val, hi_theta = mid, float(val), float(where)
    cert: dict = {}

    def stein(a):
        c = info[a]["stein"]
        return {k: c[k] for k in ("valid", "n_outside", "q_min", "p_min", "p_norm", "fp_bound")}

    if hi is not None:
        cert["violation"] = {"alpha_h": hi, "theta": hi_theta, "rho": hi_val, "stein": stein(hi),
                             "proven": info[hi]["stein"]["proven"],
                             "method": "witness frequency; Stein inertia: P has a negative eigenvalue"}
    if lo is not None:
        if criterion in ("theta0", "scalar"):
            cert["satisfaction"] = {"alpha_h": lo, "theta": theta0, "rho": lo_val, "stein": stein(lo),
                                    "proven": info[lo]["stein"]["proven"],
                                    "method": "Stein inertia at theta0: P > 0 and P - M^H P M > 0"}
        elif certify:
            bc = band_certificate(follower_lti(config, lo, loop), 1.0, theta_lo=theta_lo)
            cert["satisfaction"] = {"alpha_h": lo, "sampled_sup_rho": lo_val, "band": bc.to_dict(),
                                    "proven": bc.status == "certified",
                                    "below_theta_lo": "sampled only (rho(G(1)) = 1 structurally)",
                                    "method": "branch and bound: Stein/Lyapunov certificate per interval"}
        cert["closed_loop_stable"] = bool(info[lo]["stable_poles"])
    value = lo
    res = AlphaStar(criterion=criterion, value=value, alpha_lo=lo, alpha_hi=hi, amplification_lo=lo_val,
                    amplification_hi=hi_val, witness_theta=hi_theta, certificate=cert,
                    tol=tol, evaluations=n_eval, seconds=time.perf_counter() - t0, scan=scan)
    log.info("alpha* (%s) = %s in [%s, %s], %d evaluations, %.2f s", criterion, value, lo, hi, n_eval,
             res.seconds)
    return res
