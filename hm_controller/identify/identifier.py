"""Online identification of the driver's reaction (Theorem 1) and adaptation of the machine's belief.

The machine plans with a model of its driver: Theorem 1, Eqs. (19)-(26), with the ``human``
weights (docs/conventions.md, section 8.1). The driver's command at step ``k`` answers the plan
``U_m`` and authority sequence the controller computed ``r`` steps earlier, on the state measured
then. By Eqs. (18) and (44) that answer is

``u_d(k) = K_{h,1} x(k-r) + L_1 U_m(k-r) + g_ref ell_1 = c(theta) . z(k-r)``,

linear in the features ``z = [dv, g, U_m, 1]`` and nonlinear in the parameters. The gains of the
Riccati recursion depend on the weights only through ``q_v/r`` and ``q_g/r`` (scaling ``q_v``,
``q_g`` and ``r`` by one factor leaves Eqs. (19)-(25) unchanged), so the identifiable parameters
are ``theta = (ln(q_v/r), ln(q_g/r), ln g_ref)`` and the delay ``r`` [steps]
(docs/identification.md, section 1).

:class:`DriverIdentifier` estimates them recursively: a bank of extended Kalman filters (recursive
Gauss-Newton with exponential forgetting), one per candidate delay ``0 .. max_delay_steps``, each
linearised around its own estimate (:func:`first_command_coefficients`, batched over the bank);
the candidate with the smallest confidence-weighted prediction error is the delay
(docs/identification.md, section 2). Each filter carries a covariance, its
estimate is projected onto the physical ranges of :class:`IdentifierConfig`, and a sample that does
not excite the parameters (the parameters' share of the predicted innovation variance below
``excitation_min``) changes neither the estimate nor the covariance (no forgetting either, so the
covariance cannot wind up). :class:`BeliefAdaptation` decides when the controller adopts the
estimate as its belief (docs/identification.md, section 3).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

import numpy as np

from ..core.dynamics import PairModel
from ..core.params import MAX_GAP_REF, MAX_WEIGHT, MIN_R, Weights
from ..validation import ParameterError, check_array, check_int_range, check_range

__all__ = ["IdentifierConfig", "DriverEstimate", "DriverIdentifier", "BeliefAdaptation", "PARAMETERS",
           "identifiable", "weights_from", "identification_summary", "IdentificationRecord",
           "first_command_coefficients"]

log = logging.getLogger(__name__)

#: Forgetting factor of the noise-variance estimate per sample [-] (memory 100 samples: the
#: noise level is tracked faster than the parameters, so that the covariance of noise-free data
#: shrinks as the fit improves).
NOISE_FORGETTING = 0.99

#: Largest change of each ``ln`` parameter per sample [-].
MAX_STEP = 0.05

#: Step of the forward differences of the coefficients in ``ln(q_v/r)``, ``ln(q_g/r)`` [-].
FD_STEP = 1e-6

#: Names of the identified parameters, in the order of ``theta`` (``ln`` of each is estimated).
PARAMETERS = ("ratio_v", "ratio_g", "gap_ref")


def identifiable(weights: Weights) -> dict:
    """The identifiable parameters of ``weights``: ``{"ratio_v": q_v/r, "ratio_g": q_g/r, "gap_ref": [m]}``.

    ``ratio_v`` [1/(m/s)^2 per 1/(m/s^2)^2] and ``ratio_g`` [1/m^2 per 1/(m/s^2)^2] are what
    Theorem 1's gains depend on (docs/identification.md, section 1).
    """
    return {"ratio_v": weights.q_v / weights.r, "ratio_g": weights.q_g / weights.r, "gap_ref": weights.gap_ref}


def weights_from(base: Weights, ratio_v: float, ratio_g: float, gap_ref: float) -> Weights:
    """``base`` with the identifiable parameters replaced, keeping ``base.r`` and ``base.name``.

    Terminal weights that ``base`` sets keep their ratio to the running weights (the terminal
    weights are not identified separately, docs/identification.md, section 1).
    """
    r = base.r
    new = {"q_v": min(ratio_v * r, MAX_WEIGHT), "q_g": min(ratio_g * r, MAX_WEIGHT), "gap_ref": gap_ref}
    for key, run in (("q_v_terminal", "q_v"), ("q_g_terminal", "q_g")):
        term = getattr(base, key)
        if term is not None:
            old = getattr(base, run)
            new[key] = min(term * new[run] / old, MAX_WEIGHT) if old > 0 else term
    return replace(base, **new)


def _range(name: str, value, lo_limit: float, hi_limit: float) -> tuple:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a pair (lo, hi), got {value!r}") from None
    if not (lo_limit <= lo < hi <= hi_limit):
        raise ParameterError(f"{name} must satisfy {lo_limit:g} <= lo < hi <= {hi_limit:g}, got ({lo!r}, {hi!r})")
    return lo, hi


@dataclass(frozen=True)
class IdentifierConfig:
    """Settings of :class:`DriverIdentifier` and :class:`BeliefAdaptation` (docs/identification.md).

    Parameters
    ----------
    max_delay_steps : int
        Largest candidate reaction delay [steps], in [0, 100]; the bank holds ``0 .. max``
        (default 20: 2 s at ``dt = 0.1`` s, beyond the 0.7-1.5 s of brake reaction times).
    forgetting : float
        Exponential forgetting factor per excited sample [-], in (0.9, 1]; memory
        ``1 / (1 - forgetting)`` samples (default 0.998: 50 s at 0.1 s).
    prior_std : tuple of 3 floats
        Initial standard deviations of ``ln(q_v/r)``, ``ln(q_g/r)``, ``ln g_ref`` [-], each in
        (0, 10] (default ``(1, 1, 0.5)``: a factor e, e, 1.65 either way). Also the cap of the
        covariance's diagonal.
    noise_std : float
        Initial command-noise standard deviation [m/s^2], > 0 (default 0.1); the filter
        estimates it from its innovations.
    noise_std_min : float
        Floor of the estimated noise standard deviation [m/s^2], > 0 (default 1e-3): keeps the
        gain finite on noise-free data.
    excitation_min : float
        Excitation test [-], >= 0: a sample updates a filter only if ``J P J^T >= excitation_min
        * R`` (the parameters' share of the predicted innovation variance; default 1e-4).
    ratio_v_range, ratio_g_range : tuple
        Physical ranges of ``q_v/r`` and ``q_g/r`` (defaults ``(1e-3, 1e3)`` and ``(1e-4, 1e2)``).
    gap_ref_range : tuple
        Physical range of the desired gap [m] (default ``(0.5, 200)``).
    relinearize_tol : float
        The filters are relinearised when the best estimate has moved by more than this, or than
        its own standard deviation if larger, in any ``ln`` parameter [-] (default 0.02) ...
    relinearize_min_steps, relinearize_max_steps : int
        ... but at most once every ``min`` samples (default 20), and every ``max`` samples
        (default 100) whenever it has moved at all.
    score_window_steps : int
        Hindsight delay choice: every ``rescore_steps`` samples (default 50) the
        ``rescore_candidates`` candidates (default 5) with the smallest running score are scored
        by the exponentially weighted squared error of their *current* fit over the last
        ``score_window_steps`` samples (default 1500, 150 s; since the authority last changed),
        and the smallest is the delay.
    rescore_steps, rescore_candidates : int
        See ``score_window_steps``.
    adopt_std : float
        Adoption: the controller adopts the estimate when every parameter's standard deviation
        (of its ``ln``, i.e. relative) is below this [-] (default 0.03) ...
    adopt_interval : float
        ... at most once every this many seconds [s] (default 10) ...
    adopt_min_change : float
        ... and only if some parameter differs from the current belief by more than this,
        relatively [-] (default 0.02).
    """

    max_delay_steps: int = 20
    forgetting: float = 0.998
    prior_std: tuple = (1.0, 1.0, 0.5)
    noise_std: float = 0.1
    noise_std_min: float = 1e-3
    excitation_min: float = 1e-4
    ratio_v_range: tuple = (1e-3, 1e3)
    ratio_g_range: tuple = (1e-4, 1e2)
    gap_ref_range: tuple = (0.5, 200.0)
    relinearize_tol: float = 0.02
    relinearize_min_steps: int = 20
    relinearize_max_steps: int = 100
    score_window_steps: int = 1500
    rescore_steps: int = 50
    rescore_candidates: int = 5
    adopt_std: float = 0.03
    adopt_interval: float = 10.0
    adopt_min_change: float = 0.02

    def __post_init__(self):
        s = object.__setattr__
        s(self, "max_delay_steps", check_int_range("identify.max_delay_steps", self.max_delay_steps, 0, 100))
        s(self, "forgetting", check_range("identify.forgetting", self.forgetting, 0.9, 1.0, lo_open=True))
        ps = check_array("identify.prior_std", self.prior_std, 3, lo=0.0, hi=10.0)
        if np.any(ps <= 0):
            raise ParameterError(f"identify.prior_std must be 3 values in (0, 10], got {tuple(ps)}")
        s(self, "prior_std", tuple(float(v) for v in ps))
        s(self, "noise_std", check_range("identify.noise_std", self.noise_std, 0.0, 100.0, lo_open=True))
        s(self, "noise_std_min", check_range("identify.noise_std_min", self.noise_std_min, 0.0, 100.0,
                                             lo_open=True))
        s(self, "excitation_min", check_range("identify.excitation_min", self.excitation_min, 0.0, 1e6))
        s(self, "ratio_v_range", _range("identify.ratio_v_range", self.ratio_v_range, 1e-9, MAX_WEIGHT / MIN_R))
        s(self, "ratio_g_range", _range("identify.ratio_g_range", self.ratio_g_range, 1e-9, MAX_WEIGHT / MIN_R))
        s(self, "gap_ref_range", _range("identify.gap_ref_range", self.gap_ref_range, 1e-3, MAX_GAP_REF))
        s(self, "relinearize_tol", check_range("identify.relinearize_tol", self.relinearize_tol, 0.0, 1.0,
                                               lo_open=True))
        s(self, "relinearize_min_steps", check_int_range("identify.relinearize_min_steps",
                                                         self.relinearize_min_steps, 1))
        s(self, "relinearize_max_steps", check_int_range("identify.relinearize_max_steps",
                                                         self.relinearize_max_steps, self.relinearize_min_steps))
        s(self, "score_window_steps", check_int_range("identify.score_window_steps", self.score_window_steps, 1,
                                                      100_000))
        s(self, "rescore_steps", check_int_range("identify.rescore_steps", self.rescore_steps, 1))
        s(self, "rescore_candidates", check_int_range("identify.rescore_candidates", self.rescore_candidates, 1))
        s(self, "adopt_std", check_range("identify.adopt_std", self.adopt_std, 0.0, 10.0, lo_open=True))
        s(self, "adopt_interval", check_range("identify.adopt_interval", self.adopt_interval, 0.0, 1e9))
        s(self, "adopt_min_change", check_range("identify.adopt_min_change", self.adopt_min_change, 0.0, 10.0))

    @property
    def log_bounds(self) -> tuple:
        """Lower and upper bounds of ``theta`` (the ``ln`` of the ranges), arrays (3,)."""
        rng = (self.ratio_v_range, self.ratio_g_range, self.gap_ref_range)
        return np.log([r[0] for r in rng]), np.log([r[1] for r in rng])


@dataclass(frozen=True)
class DriverEstimate:
    """The identifier's current estimate.

    Attributes
    ----------
    ratio_v, ratio_g : float
        ``q_v/r`` and ``q_g/r`` [-].
    gap_ref : float
        Desired gap [m].
    delay_steps : int
        Reaction delay [steps] (the best candidate of the bank).
    std : tuple of 3 floats
        Standard deviations of ``ln ratio_v``, ``ln ratio_g``, ``ln gap_ref`` [-] (relative
        uncertainties).
    noise_std : float
        Estimated standard deviation of the command noise [m/s^2] (model error included).
    updates : int
        Samples that updated the best candidate's filter.
    """

    ratio_v: float
    ratio_g: float
    gap_ref: float
    delay_steps: int
    std: tuple
    noise_std: float
    updates: int

    def as_dict(self) -> dict:
        """The parameters as ``{name: value}`` (:data:`PARAMETERS` and ``delay_steps``)."""
        return {"ratio_v": self.ratio_v, "ratio_g": self.ratio_g, "gap_ref": self.gap_ref,
                "delay_steps": self.delay_steps}


def first_command_coefficients(dt: float, alphas, ratio_v, ratio_g, gap_ref, terminal=(1.0, 1.0)) -> np.ndarray:
    """Coefficients of Theorem 1's first command for a batch of parameters, vectorised.

    ``u_{h,1} = c . [dv, g, U_m, 1]`` with ``c = [K_{h,1}, L_1, g_ref ell_1]`` (Eqs. (18)-(26),
    (44)): the first row of :func:`hm_controller.core.human.reaction_of` (which the tests require it
    to equal), computed for ``B`` parameter sets at once. With ``r = 1`` (the reaction depends on
    the ratios only), the Riccati recursion (19)-(25) runs backwards on ``(B,)`` arrays, and the
    row of ``F_2``'s affine map that ``S_{h,1}`` reads (docs/conventions.md, section 3.2) is the
    closed loop's speed-difference response to a unit at state 2, one forward pass.

    Parameters
    ----------
    dt : float
        Interval [s].
    alphas : array_like (K-1,)
        Authority sequence [-].
    ratio_v, ratio_g : array_like (B,)
        ``q_v/r`` and ``q_g/r`` [-].
    gap_ref : array_like (B,)
        Desired gaps [m].
    terminal : tuple of 2 floats
        Terminal weights as multiples of the running ones (``q_v^K / q_v``, ``q_g^K / q_g``).

    Returns
    -------
    ndarray (B, K+2)
    """
    a = np.atleast_1d(np.asarray(ratio_v, dtype=float))
    b = np.atleast_1d(np.asarray(ratio_g, dtype=float))
    g = np.atleast_1d(np.asarray(gap_ref, dtype=float))
    alphas = np.asarray(alphas, dtype=float)
    n = alphas.size
    bh = (-dt * alphas).tolist()                   # B_{h,k} = alpha_{h,k} B, B = [-dt, 0]^T (Eq. (6))
    bm = (-dt * (1.0 - alphas)).tolist()
    B = a.size
    d00, d01, d11 = terminal[0] * a, np.zeros(B), terminal[1] * b
    dn00, dn01 = np.empty((n, B)), np.empty((n, B))
    for i in range(n - 1, -1, -1):                  # Eqs. (19)-(25): D_{k+1} -> D_k
        dn00[i], dn01[i] = d00, d01
        b2 = bh[i] * bh[i]
        w0 = d00 + dt * d01
        t1 = d01 + dt * d11
        s = b2 / (1.0 + b2 * d00)
        sw = s * w0
        d00, d01, d11 = a + w0 + dt * t1 - sw * w0, t1 - sw * d01, b + d11 - s * d01 * d01
    bh_, bm_ = np.array(bh)[:, None], np.array(bm)[:, None]
    t = -bh_ / (1.0 + bh_ * bh_ * dn00)             # T_k = -H_{h,k} B_{h,k}^T (Eqs. (19), (47))
    w0 = dn00 + dt * dn01
    K0, K1 = w0 * t, dn01 * t                      # Eq. (20)
    nk0, nk1 = bh_ * K0, bh_ * K1                  # N_k = [[1 + nk0, nk1], [dt, 1]] (Eq. (23))
    c0 = (nk0 * dn00 + w0) * bm_                   # c_k = N_k^T D_{k+1} B_{m,k} (Eq. (26))
    c1 = (nk1 * dn00 + dn01) * bm_
    # tau_m: dv at state m after a unit dv at state 1 (0-based), G_m = dt sum_{l<m} tau_l
    tau = np.zeros((n + 1, B))
    G = np.zeros((n + 1, B))
    tau[1] = 1.0
    for m in range(2, n + 1):
        G[m - 1] = G[m - 2] + dt * tau[m - 2]
        tau[m] = (1.0 + nk0[m - 1]) * tau[m - 1] + nk1[m - 1] * G[m - 1]
    G[n] = G[n - 1] + dt * tau[n - 1]
    out = np.empty((B, n + 3))
    t0 = t[0]
    out[:, 0], out[:, 1] = K0[0], K1[0]
    out[:, 2:n + 2] = (t0 * (c0 * tau[:n] + c1 * G[:n])).T
    out[:, 2] += t0 * bm[0] * dn00[0]             # P_{h,1} (Eq. (21))
    # reference part: phi_2's dv-row, q = -[q_g, ..., q_g, q_g^K] on the gaps (Eq. (26))
    cnt = dt * np.arange(n - 1, -1, -1.0)[:, None]
    ell = -b * (cnt * tau[:n]).sum(0) - terminal[1] * b * dt * tau[:n].sum(0)
    out[:, n + 2] = g * t0 * ell
    return out


class DriverIdentifier:
    """Recursive identification of ``(q_v/r, q_g/r, g_ref)`` and the reaction delay (module docstring).

    Call :meth:`observe` once per control step, after the controller's step, with the state
    measured at that step, the machine plan and authority sequence the controller computed, and
    the driver's command applied at that step.

    Parameters
    ----------
    dt : float
        Control interval [s].
    horizon : int
        ``K`` of the controller (``U_m`` has ``K - 1`` entries).
    initial : Weights
        Initial guess (the controller's belief); its values are projected onto the ranges.
    config : IdentifierConfig, optional
        Settings (default :class:`IdentifierConfig()`).
    """

    def __init__(self, dt: float, horizon: int, initial: Weights, config: IdentifierConfig | None = None):
        self.config = cfg = IdentifierConfig() if config is None else config
        if not isinstance(cfg, IdentifierConfig):
            raise ParameterError(f"config must be an IdentifierConfig, got {type(cfg).__name__}")
        if not isinstance(initial, Weights):
            raise ParameterError(f"initial must be a Weights instance, got {type(initial).__name__}")
        self.model = PairModel(dt)
        self.n = n = check_int_range("horizon", horizon, 2) - 1
        self.base = initial
        self.lo, self.hi = cfg.log_bounds
        self.lo_lin, self.hi_lin = np.array((cfg.ratio_v_range, cfg.ratio_g_range, cfg.gap_ref_range)).T
        p = identifiable(initial)
        th0 = np.log(np.maximum([p[k] for k in PARAMETERS], 1e-300))
        th0 = np.clip(th0, self.lo, self.hi)
        D = cfg.max_delay_steps + 1
        self.size = D
        self.theta = np.tile(th0, (D, 1))
        self.P0 = np.diag(np.square(cfg.prior_std))
        self.P = np.tile(self.P0, (D, 1, 1))
        self.pmax = np.square(np.array(cfg.prior_std))
        self.noise_var = np.full(D, cfg.noise_std ** 2)
        self.score = np.zeros(D)
        self.updates = np.zeros(D, dtype=int)
        self.lam = cfg.forgetting
        self.var_min = cfg.noise_std_min ** 2
        # ring buffer of the features z = [dv, g, U_m, 1] and the authority of each step
        self._Z = np.zeros((D, n + 3))
        self._Z[:, -1] = 1.0
        self._alpha_id = np.full(D, -1, dtype=np.int64)
        self._alpha_ids: dict = {}
        self._alphas: dict = {}
        #: per ring slot, the slots of steps k, k-1, ..., k-D+1 (candidate delays 0 .. D-1)
        self._idx = [(slot - np.arange(D)) % D for slot in range(D)]
        self.k = 0
        self.samples = 0
        # per candidate: the linearisation point and C = [c, dc/dln a, dc/dln b, dc/dln g]
        self._C = np.zeros((D, n + 3, 4))
        self._T0 = self.theta.copy()
        self._lin_aid = -1
        self._since = 0
        #: number of relinearisations of the bank (each one batch of 3 (D) Theorem 1 recursions)
        self.linearizations = 0
        self._terminal = tuple(
            (getattr(initial, t) / getattr(initial, r)) if getattr(initial, t) is not None and getattr(initial, r) > 0
            else 1.0 for t, r in (("q_v_terminal", "q_v"), ("q_g_terminal", "q_g")))
        self._next_id = 0
        self._best = 0
        # history for the hindsight delay choice: features and commands of the last W + D steps
        W = cfg.score_window_steps
        self._Hs = W + D
        self._Hz = np.zeros((self._Hs, n + 3))
        self._Hy = np.zeros(self._Hs)
        self._wts = self.lam ** np.arange(W - 1, -1, -1.0)
        self._run = 0                                   # scored samples since the authority changed
        #: hindsight cost of the candidates last rescored ({delay: cost [(m/s^2)^2]})
        self.hindsight: dict = {}

    # -- the Theorem 1 map ---------------------------------------------------------------------
    def coefficients(self, theta, alphas) -> np.ndarray:
        """``c(theta)`` (B, K+2) such that the driver's first command is ``c . [dv, g, U_m, 1]`` [m/s^2].

        :func:`first_command_coefficients` for ``theta`` (3,) or (B, 3) and the authority
        sequence ``alphas`` (K-1 values [-]).
        """
        th = np.exp(np.atleast_2d(np.asarray(theta, dtype=float)))
        return first_command_coefficients(self.model.dt, alphas, th[:, 0], th[:, 1], th[:, 2], self._terminal)

    def _relinearize(self, aid: int) -> None:
        """Linearise every candidate's model around its own estimate, for the authority ``aid``:
        ``C_d = [c, dc/dln a, dc/dln b, dc/dln g]`` (forward differences in the ratios, exact in
        the gap), all candidates in one batch."""
        D = self.size
        th = np.repeat(self.theta, 3, axis=0)
        th[1::3, 0] += FD_STEP
        th[2::3, 1] += FD_STEP
        c = self.coefficients(th, self._alphas[aid]).reshape(D, 3, -1)
        C = self._C
        C[:, :, 0] = c[:, 0]
        C[:, :, 1] = (c[:, 1] - c[:, 0]) / FD_STEP
        C[:, :, 2] = (c[:, 2] - c[:, 0]) / FD_STEP
        C[:, :, 3] = 0.0
        C[:, -1, 3] = c[:, 0, -1]                       # d(g ell)/d ln g = g ell
        self._T0[:] = self.theta
        self._lin_aid = aid
        self._since = 0
        self.linearizations += 1

    def _alpha_id_of(self, alphas: np.ndarray) -> int:
        key = alphas.tobytes()
        aid = self._alpha_ids.get(key)
        if aid is None:
            if len(self._alpha_ids) >= 64:                # forget authorities no longer in the window
                live = set(self._alpha_id.tolist())
                for kk, v in list(self._alpha_ids.items()):
                    if v not in live:
                        del self._alpha_ids[kk]
                        self._alphas.pop(v, None)
            aid = self._next_id
            self._next_id += 1
            self._alpha_ids[key] = aid
            self._alphas[aid] = alphas.copy()
        return aid

    # -- one sample ----------------------------------------------------------------------------
    def observe(self, state, U_m, alphas, u_driver: float) -> bool:
        """Record step ``k`` and update the bank with the driver's command of step ``k``.

        Parameters
        ----------
        state : array_like (2,)
            ``[dv, g]`` measured at this step [m/s, m].
        U_m : array_like (K-1,)
            Machine plan computed at this step [m/s^2].
        alphas : array_like (K-1,)
            Authority sequence of this step [-].
        u_driver : float
            The driver's command applied at this step [m/s^2]; a non-finite value (no command)
            records the step without an update.

        Returns
        -------
        bool
            Whether the best candidate's filter was updated (the sample excited it).

        Raises
        ------
        ParameterError
            For a non-finite state or plan (nothing is recorded).
        """
        D = self.size
        slot = self.k % D
        z = self._Z[slot]
        z[0], z[1] = state
        z[2:-1] = U_m
        if not np.isfinite(z).all():
            raise ParameterError("identifier: state and U_m must be finite, got "
                                 f"state={tuple(state)!r} and {int(np.sum(~np.isfinite(z[2:-1])))} non-finite U_m")
        alphas = np.asarray(alphas, dtype=float)
        self._alpha_id[slot] = aid = self._alpha_id_of(alphas)
        step = self.k
        self._Hz[step % self._Hs] = z
        self.k += 1
        if not math.isfinite(u_driver):
            self._run = 0                               # the hindsight window must be contiguous
            return False
        if self.k < D:
            return False
        ids = self._alpha_id
        if not (ids == aid).all():                      # the authority changed within the window
            self._run = 0
            return False
        cfg = self.config
        if aid != self._lin_aid:
            self._relinearize(aid)
            self._run = 0
        elif self._since >= cfg.relinearize_min_steps:
            moved = np.abs(self.theta - self._T0)
            # moves within the estimate's own uncertainty do not matter (the linearisation
            # error is quadratic in the move)
            tol = max(cfg.relinearize_tol, math.sqrt(float(self.P[self._best].diagonal().max())))
            if moved[self._best].max() > tol or (
                    self._since >= cfg.relinearize_max_steps and moved.max() > 0.0):
                self._relinearize(aid)
        self._since += 1
        self.samples += 1
        # candidate d reads the features of step k - d
        HJ = np.matmul(self._Z[self._idx[slot]][:, None, :], self._C)[:, 0, :]
        T0 = self._T0
        J = HJ[:, 1:]
        e = u_driver - HJ[:, 0] - (J * (self.theta - T0)).sum(1)
        P = self.P
        PJ = (P @ J[:, :, None])[:, :, 0]
        jpj = (J * PJ).sum(1)
        R = np.maximum(self.noise_var, self.var_min)
        S = jpj + R
        lam = self.lam
        excited = jpj >= self.config.excitation_min * R
        # delay score: the candidate's prediction errors, each weighted by R_min / (J P J^T + R_min)
        # -- the least-squares cost increment at the noise floor -- so that the errors made
        # while its parameters were uncertain (the start) do not decide the delay; noise: the
        # innovations normalised by their predicted variance
        e2 = e * e
        self.score *= lam
        self.score += (1.0 - lam) * e2 * (self.var_min / (jpj + self.var_min))
        self.noise_var += (1.0 - NOISE_FORGETTING) * (e2 * (R / S) - self.noise_var)
        G = PJ * (excited / S)[:, None]
        # a step of at most MAX_STEP in each ln parameter per sample: far from the estimate the
        # linearisation is poor, and a full Gauss-Newton step can throw the filter off
        step_ = G * e[:, None]
        np.minimum(step_, MAX_STEP, out=step_)
        np.maximum(step_, -MAX_STEP, out=step_)
        th = self.theta
        th += step_
        np.minimum(th, self.hi, out=th)                  # projection onto the ranges
        np.maximum(th, self.lo, out=th)
        P -= G[:, :, None] * PJ[:, None, :]
        P *= np.where(excited, 1.0 / lam, 1.0)[:, None, None]
        diag = P.reshape(-1, 9)[:, ::4]
        if (diag > self.pmax).any():                    # cap the covariance at the prior's
            f = np.sqrt(np.minimum(self.pmax / np.maximum(diag, 1e-300), 1.0))
            P *= f[:, :, None] * f[:, None, :]
        self.updates += excited
        self._Hy[step % self._Hs] = u_driver
        self._run += 1
        if self._run >= cfg.rescore_steps and self._run % cfg.rescore_steps == 0:
            self._rescore(step)
        elif self._run < cfg.rescore_steps:
            self._best = int(np.argmin(self.score))
        return bool(excited[self._best])

    def _rescore(self, step: int) -> None:
        """The hindsight delay choice of :class:`IdentifierConfig` (``score_window_steps``): the
        leading candidates' current fits, evaluated over the recorded window."""
        D, cfg, Hs = self.size, self.config, self._Hs
        m = min(self._run, cfg.score_window_steps)
        M = min(cfg.rescore_candidates, D)
        cands = set(np.argpartition(self.score, M - 1)[:M].tolist()) if D > M else set(range(D))
        cands = sorted(cands | {self._best})
        idx = np.array(cands)
        # current coefficients of each candidate (its linearisation at its estimate)
        c = self._C[idx, :, 0] + np.einsum("dja,da->dj", self._C[idx, :, 1:], self.theta[idx] - self._T0[idx])
        F = self._Hz[(step - m - D + 2 + np.arange(m + D - 1)) % Hs]          # steps k-m+1-(D-1) .. k
        Y = self._Hy[(step - m + 1 + np.arange(m)) % Hs]
        pred = F @ c.T
        w = self._wts[-m:]
        cost = {}
        for j, d in enumerate(cands):
            r = Y - pred[D - 1 - d:D - 1 - d + m, j]
            cost[d] = float(w @ (r * r)) / float(w.sum())
        self.hindsight = cost
        self._best = min(cost, key=cost.get)

    # -- results -------------------------------------------------------------------------------
    @property
    def estimate(self) -> DriverEstimate:
        """The best candidate's estimate (:class:`DriverEstimate`)."""
        b = self._best
        a, g_, gap = np.clip(np.exp(self.theta[b]), self.lo_lin, self.hi_lin)
        std = np.sqrt(np.maximum(np.diag(self.P[b]), 0.0))
        return DriverEstimate(ratio_v=float(a), ratio_g=float(g_), gap_ref=float(gap), delay_steps=int(b),
                              std=tuple(float(s) for s in std),
                              noise_std=float(math.sqrt(max(self.noise_var[b], self.var_min))),
                              updates=int(self.updates[b]))

    def weights(self, base: Weights | None = None) -> Weights:
        """The estimate as :class:`Weights`: ``base`` (default the initial belief) with its ``r``."""
        e = self.estimate
        return weights_from(self.base if base is None else base, e.ratio_v, e.ratio_g, e.gap_ref)


class BeliefAdaptation:
    """When the controller adopts the identifier's estimate as its belief (docs/identification.md, section 3).

    The estimate is adopted at time ``t`` when every standard deviation of
    :attr:`DriverEstimate.std` is below ``adopt_std``, the last adoption is at least
    ``adopt_interval`` seconds ago, and some parameter differs from the current belief by more
    than ``adopt_min_change`` relatively.

    Parameters
    ----------
    config : IdentifierConfig
        Settings.
    """

    def __init__(self, config: IdentifierConfig):
        self.config = config
        self.last = -math.inf
        self.count = 0
        self.first_at: float | None = None

    def propose(self, t: float, estimate: DriverEstimate, belief: Weights) -> Weights | None:
        """The new belief [weights] to adopt at ``t`` [s], or ``None``."""
        cfg = self.config
        if max(estimate.std) >= cfg.adopt_std or t - self.last < cfg.adopt_interval:
            return None
        cur = identifiable(belief)
        new = estimate.as_dict()
        change = max(abs(math.log(new[k] / cur[k])) if cur[k] > 0 else math.inf for k in PARAMETERS)
        if change <= cfg.adopt_min_change:
            return None
        self.last = t
        self.count += 1
        if self.first_at is None:
            self.first_at = t
        log.info("t=%.1f s: belief adopted: %s (std %s)", t, new, estimate.std)
        return weights_from(belief, estimate.ratio_v, estimate.ratio_g, estimate.gap_ref)


#: Relative error [-] below which :func:`identification_summary` counts an estimate as converged
#: (the 10 % of docs/identification.md, section 4).
CONVERGED_REL_ERROR = 0.1


def identification_summary(trace: np.ndarray, dt: float, true, true_delay: int | None,
                           belief_updates, first_adoption) -> dict:
    """The ``"identification"`` block of ``measures.json`` (docs/identification.md, section 4).

    Parameters
    ----------
    trace : ndarray (N, n, 5)
        Per step and CAV: ``ratio_v``, ``ratio_g``, ``gap_ref`` [m], delay [steps] and the largest
        standard deviation [-] of the estimate (NaN after the end of a run cut by a collision).
    dt : float
        Step [s].
    true : Weights, sequence of n Weights, or None
        The true drivers' weights (one for all CAVs or one per CAV; ``None``: a driver outside
        the model class, e.g. IDM: no errors are given).
    true_delay : int or None
        The true reaction delay [steps].
    belief_updates, first_adoption : sequence
        Per CAV, how often the controller adopted the estimate and when first [s] (or ``None``).

    Returns
    -------
    dict
        Per key a list over the CAVs: ``true``, ``estimate``, ``std`` (largest of the three),
        ``rel_error`` (``delay_steps``: whether it equals the true delay); ``converged_at`` (the
        time [s] from which every ratio and the gap stay within :data:`CONVERGED_REL_ERROR` and the
        delay is exact; ``None`` if never), ``belief_updates``, ``first_adoption`` [s].
    """
    ok = np.all(np.isfinite(trace[:, :, :4]), axis=(1, 2))
    tr = trace[ok]
    last = tr[-1]
    n = trace.shape[1]
    keys = PARAMETERS + ("delay_steps",)
    out = {"true": None, "estimate": {k: [float(last[i, j]) if j < 3 else int(last[i, j]) for i in range(n)]
                                      for j, k in enumerate(keys)},
           "std": [float(s) for s in last[:, 4]], "rel_error": None, "converged_at": None,
           "belief_updates": [int(c) for c in belief_updates],
           "first_adoption": [None if f is None else float(f) for f in first_adoption]}
    if true is None:
        return out
    trues = list(true) if isinstance(true, (list, tuple)) else [true] * n
    ref = np.array([[identifiable(w)[k] for k in PARAMETERS] for w in trues])          # (n, 3)
    out["true"] = {**{k: [float(v) for v in ref[:, j]] for j, k in enumerate(PARAMETERS)},
                   "delay_steps": [true_delay] * n}
    err = np.abs(tr[:, :, :3] / ref - 1.0)                    # (N, n, 3)
    out["rel_error"] = {k: [float(err[-1, i, j]) for i in range(n)] for j, k in enumerate(PARAMETERS)}
    out["rel_error"]["delay_steps"] = [int(last[i, 3]) == true_delay for i in range(n)]
    good = (err.max(axis=2) <= CONVERGED_REL_ERROR) & (tr[:, :, 3] == true_delay)   # (N, n)
    conv = []
    for i in range(n):
        bad = np.flatnonzero(~good[:, i])
        if bad.size == 0:
            conv.append(0.0)
        elif bad[-1] == good.shape[0] - 1:
            conv.append(None)
        else:
            conv.append(float((bad[-1] + 1) * dt))
    out["converged_at"] = conv
    return out


@dataclass(frozen=True)
class IdentificationRecord:
    """What online identification did in one run (:attr:`hm_controller.sim.loop.SimResult.identification`).

    Attributes
    ----------
    trace : ndarray (N, n, 5)
        Per step and CAV: ``ratio_v``, ``ratio_g``, ``gap_ref`` [m], delay [steps] and the largest
        standard deviation [-] of the estimate (NaN after the end of a run cut by a collision).
    dt : float
        Step [s].
    true : tuple of Weights or None
        Per CAV the true driver's weights (``None``: a driver outside the model class, e.g. IDM).
    true_delay : int or None
        The true reaction delay [steps] (``None`` likewise).
    beliefs : tuple of Weights
        The belief each controller ended the run with.
    belief_updates : tuple of int
        Per CAV, how often its controller adopted the estimate.
    first_adoption : tuple of (float or None)
        Per CAV, when it first did [s].
    """

    trace: np.ndarray
    dt: float
    true: tuple | None
    true_delay: int | None
    beliefs: tuple
    belief_updates: tuple
    first_adoption: tuple

    def summary(self) -> dict:
        """The ``"identification"`` block of ``measures.json`` (:func:`identification_summary`)."""
        return identification_summary(self.trace, self.dt, None if self.true is None else list(self.true),
                                      self.true_delay, self.belief_updates, self.first_adoption)
