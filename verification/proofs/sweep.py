"""String stability proven for every ``alpha_h`` of an interval: boxes in ``alpha_h`` x ``theta``,
an adaptive sweep upwards from ``alpha_h = 0``, and the claim ``alpha_star_band_proof``.

:func:`verification.bounds.alpha_star` proves ``rho(G(exp(j theta))) <= 1`` at scan points in
``alpha_h``; this module proves it for *every* ``alpha_h`` of an interval ``[0, a]`` and every
``theta`` of ``[theta_lo, theta_hi]``, with an :class:`~verification.proofs.enclosure.Enclosure` of
the follower over each ``alpha`` box: Taylor models (:class:`verification.proofs.taylor.TaylorLTI`,
the default ``method="taylor-model"``) or balls (:class:`verification.proofs.balls.BallLTI`,
``method="ball"``).

One box (:func:`prove_box`)
---------------------------
On an ``alpha`` box, :func:`certify_frequency` covers ``[theta_lo, theta_hi]`` by intervals
(log-spaced edges below 0.05 rad/sample), each proven by :meth:`Enclosure.bound
<verification.proofs.enclosure.Enclosure.bound>` or bisected, until all are proven, a
floating-point witness (``rho > 1`` at a point) is found, or the budget is spent; then
:meth:`Enclosure.stable <verification.proofs.enclosure.Enclosure.stable>` proves internal stability
on the box.

The sweep (:func:`sweep_piece`, :func:`prove_alpha_range`)
----------------------------------------------------------
``[0, alpha_hi]`` is cut into independent pieces (a mapper may evaluate them anywhere). Each piece
is swept upwards: a proven box lets the next be 1.5 times wider (up to ``width``), a box that is
not proven is halved (down to ``min_width``), and the piece stops at a box that fails at
``min_width``, at a witness, or when the budget is spent. Internal stability is proven on its own,
wider boxes (doubling on success). The proven ``theta`` partition of a box is the starting
partition of the next one. The claim joins the pieces from 0 up to the first piece that stops
early: ``[0, a]`` is covered by proven boxes without a gap.

What is proven, and under which assumptions
-------------------------------------------
For the preset's parameters as binary64 numbers (``dt = 0.1`` is the double nearest 0.1), the
linear regime (no active constraint of Theorem 2's QP, no actuator saturation, no speed clip;
the follower of :mod:`verification.lti`), a constant authority ``alpha_h`` and the chain
input/output ``w = [plan, a]`` (the monitors are not part of the claim): for every
``alpha_h`` in ``alpha_range`` the follower is internally stable (with a time-headway machine:
its relative dynamics; the cruise-speed mode, an eigenvalue exactly 1, is left out, see
:meth:`verification.proofs.balls.BallLTI.relative_A`) and ``rho(G(exp(j theta))) < 1`` for every
``theta`` in ``theta_range``. Floating point enters only to *choose* certificates (``P``, Cholesky
factors, balancing scales, the midpoint's largest singular value, with stated backward-error
allowances); every inequality that proves is checked in rigorous arithmetic. The gap references
enter only the affine part of the law (``p``), not ``A, B, C, D``: the claim does not depend on
them.

Low frequencies: ``G(1)`` has the eigenvalue 1 for a constant-spacing or headway platoon (a
constant acceleration offset of the predecessor is followed exactly), so ``rho -> 1`` as
``theta -> 0`` and no certificate with a margin reaches ``theta = 0``; the band is proven on
``[theta_lo, pi]`` and below ``theta_lo`` the result is sampled only (reported as such).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from hm_controller.core.controller import ControllerConfig
from hm_controller.validation import ParameterError, check_range

from ..lti import LoopParams
from .balls import ball_lti
from .intervals import ball, require_flint
from .taylor import TaylorLTI

__all__ = ["BoxResult", "certify_frequency", "prove_box", "prove_stability", "SweepPiece", "PieceResult",
           "sweep_piece", "join_pieces", "BandProof", "prove_alpha_range", "alpha_star_band_proof", "METHODS",
           "TM_DEGREE", "ALPHA_LIMITED"]

log = logging.getLogger(__name__)

#: Methods of :func:`prove_box`: Taylor models in ``alpha_h`` (:mod:`verification.proofs.taylor`,
#: the default) or balls with the mean-value form (:mod:`verification.proofs.balls`).
METHODS = ("taylor-model", "ball")
#: Degree of the Taylor models in ``alpha_h`` [-].
TM_DEGREE = 8
#: Relative ``theta`` half-width below which an open interval of an ``alpha`` box is tested at its
#: centre frequency alone (:func:`certify_frequency`).
ALPHA_LIMITED = 0.02


@dataclass(frozen=True)
class BoxResult:
    """Outcome of :func:`prove_box` on ``alpha in [alpha_lo, alpha_hi]``, ``theta in [theta_lo, theta_hi]``.

    Attributes
    ----------
    alpha_lo, alpha_hi : float
        The ``alpha_h`` box [-].
    theta_lo, theta_hi : float
        The frequency interval [rad/sample].
    status : str
        ``"proven"``, ``"witness"`` (``rho > 1`` at a sample: floating point, not a proof of
        violation), ``"unstable"`` (internal stability not proven) or ``"undecided"``.
    witness_theta : float or None
        Frequency [rad/sample] of a witness or of the first interval that stayed open.
    max_rho_mid : float
        Largest ``rho`` at the grid midpoints [-] (sampled).
    evaluations : int
        Number of frequency evaluations (:meth:`Enclosure.bound
        <verification.proofs.enclosure.Enclosure.bound>` calls).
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


def _initial_edges(theta_lo: float, theta_hi: float, n0: int) -> np.ndarray:
    """Edges of the first partition of ``[theta_lo, theta_hi]``: log-spaced below 0.05 rad/sample."""
    lo_edge = max(theta_lo, 1e-6)
    k_log = n0 // 3 if lo_edge < 0.05 else 0
    e_log = np.geomspace(lo_edge, min(0.05, theta_hi), k_log + 1) if k_log else np.array([theta_lo])
    e_lin = (np.linspace(max(0.05, theta_lo), theta_hi, n0 - k_log + 1) if theta_hi > 0.05
             else np.array([theta_hi]))
    return np.concatenate([e_log, e_lin])


def certify_frequency(bsys, theta_lo: float, theta_hi: float, n0: int = 64, min_width: float = 1e-7,
                      max_evaluations: int = 4000, deadline: float | None = None, edges=None,
                      leaves: list | None = None):
    """Prove ``rho(G(exp(j theta))) < 1`` on ``[theta_lo, theta_hi]`` for every system of ``bsys``.

    Parameters
    ----------
    bsys : verification.proofs.enclosure.Enclosure
        The follower over an ``alpha`` box.
    theta_lo, theta_hi : float
        The frequency interval [rad/sample] (equal: one frequency).
    n0 : int
        Intervals of the first partition (log-spaced edges below 0.05 rad/sample).
    min_width : float
        Half-width [rad/sample] below which an open interval is not split further.
    max_evaluations : int
        Budget of :meth:`~verification.proofs.enclosure.Enclosure.bound` calls.
    deadline : float, optional
        Budget on :func:`time.perf_counter` [s].
    edges : sequence of float, optional
        An initial partition of ``[theta_lo, theta_hi]`` instead (e.g. the proven intervals of a
        neighbouring ``alpha`` box: fewer intervals fail before they are split).
    leaves : list, optional
        The proven intervals ``(lo, hi)`` are appended to it.

    Returns
    -------
    tuple
        ``(status, witness_theta, max_rho_mid, evaluations)``; ``status`` is ``"proven"``,
        ``"witness"`` or ``"undecided"`` (the budget spent, or an interval too narrow).
    """
    if theta_hi == theta_lo:
        st, rho = bsys.bound(theta_lo, 0.0)
        return ("proven" if st == "proven" else st if st == "witness" else "undecided"), \
            (None if st == "proven" else theta_lo), rho, 1
    if edges is None:
        edges = _initial_edges(theta_lo, theta_hi, n0)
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


def _driver_balls(driver_scale):
    return None if driver_scale is None else (ball(*driver_scale[0]), ball(*driver_scale[1]))


def _enclosure(config, loop, alpha_lo, alpha_hi, driver_scale, method):
    """The follower over ``[alpha_lo, alpha_hi]`` for ``method`` (None if the Taylor models cannot
    be had on so wide a box: a divisor or the condensed Hessian not proven away from 0)."""
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if method == "ball":
        return ball_lti(config, (alpha_lo, alpha_hi), loop, _driver_balls(driver_scale))
    try:
        return TaylorLTI(config, loop, alpha_lo, alpha_hi, TM_DEGREE, _driver_balls(driver_scale))
    except ZeroDivisionError:
        return None


def prove_box(config: ControllerConfig, loop: LoopParams, alpha_lo: float, alpha_hi: float, theta_lo: float,
              theta_hi: float, driver_scale=None, max_evaluations: int = 4000, stability: bool = True,
              deadline: float | None = None, theta_edges=None, leaves: list | None = None,
              method: str = "taylor-model") -> BoxResult:
    """Prove internal stability and ``rho < 1`` on one ``alpha`` x ``theta`` box (a map function).

    Parameters
    ----------
    config : ControllerConfig
        Controller (constraints assumed inactive).
    loop : LoopParams
        Driver delay, V2V delay and actuator lag.
    alpha_lo, alpha_hi : float
        The ``alpha_h`` box [-].
    theta_lo, theta_hi : float
        The frequency interval [rad/sample].
    driver_scale : ((float, float), (float, float)) or None
        Intervals of the true driver's multipliers of ``q_v``, ``q_g`` [-], or ``None`` (the belief).
    max_evaluations : int
        Budget of :func:`certify_frequency`.
    stability : bool
        ``False`` leaves internal stability to the caller (:func:`prove_stability`).
    deadline : float, optional
        Budget on :func:`time.perf_counter` [s].
    theta_edges, leaves : optional
        As ``edges``, ``leaves`` of :func:`certify_frequency`.
    method : str
        One of :data:`METHODS`.

    Returns
    -------
    BoxResult
        Independent boxes can be evaluated anywhere.
    """
    bsys = _enclosure(config, loop, alpha_lo, alpha_hi, driver_scale, method)
    if bsys is None:
        return BoxResult(alpha_lo, alpha_hi, theta_lo, theta_hi, "undecided", theta_lo, float("nan"), 0)
    st, wt, rmax, ne = certify_frequency(bsys, theta_lo, theta_hi, max_evaluations=max_evaluations, deadline=deadline,
                                         edges=theta_edges, leaves=leaves)
    if stability and st == "proven" and not bsys.stable():   # the costlier proof only when needed
        st = "unstable"
    return BoxResult(alpha_lo, alpha_hi, theta_lo, theta_hi, st, wt, rmax, ne)


def prove_stability(config: ControllerConfig, loop: LoopParams, alpha_lo: float, alpha_hi: float,
                    driver_scale=None, method: str = "taylor-model") -> bool:
    """Proof of internal stability for every ``alpha_h`` in ``[alpha_lo, alpha_hi]`` [-]
    (:meth:`Enclosure.stable <verification.proofs.enclosure.Enclosure.stable>` of ``method``'s enclosure)."""
    bsys = _enclosure(config, loop, alpha_lo, alpha_hi, driver_scale, method)
    return bsys is not None and bsys.stable()


@dataclass(frozen=True)
class SweepPiece:
    """One independent piece ``[alpha_lo, alpha_hi]`` of :func:`prove_alpha_range`, the argument of
    :func:`sweep_piece` (picklable: a distributed map sends it to a worker).

    Attributes
    ----------
    config : ControllerConfig
        Controller (constraints assumed inactive).
    loop : LoopParams
        Driver delay, V2V delay and actuator lag.
    alpha_lo, alpha_hi : float
        The piece [-].
    theta_lo, theta_hi : float
        Frequencies of the claim [rad/sample].
    width, min_width : float
        Widest and narrowest ``alpha`` box [-].
    driver_scale : ((float, float), (float, float)) or None
        True driver's multiplier intervals (:func:`prove_box`).
    max_evaluations : int
        Budget of one box's :func:`certify_frequency`.
    until : float or None
        Wall-clock deadline (:func:`time.time`) [s] shared by all pieces, wherever they run.
    method : str
        One of :data:`METHODS`.
    """

    config: ControllerConfig
    loop: LoopParams
    alpha_lo: float
    alpha_hi: float
    theta_lo: float
    theta_hi: float
    width: float
    min_width: float
    driver_scale: tuple | None = None
    max_evaluations: int = 4000
    until: float | None = None
    method: str = "taylor-model"


@dataclass(frozen=True)
class PieceResult:
    """What :func:`sweep_piece` proved on a :class:`SweepPiece`.

    Attributes
    ----------
    top : float or None
        ``[alpha_lo, top]`` is covered by proven boxes without a gap [-] (``None``: not even the
        first box).
    boxes : list of dict
        Every box evaluated (:meth:`BoxResult.to_dict`).
    failure : dict or None
        The box at which the piece stopped early (or ``{"alpha_lo", "alpha_hi", "status":
        "budget spent"}``); ``None`` if it reached ``alpha_hi``.
    """

    top: float | None
    boxes: list = field(default_factory=list)
    failure: dict | None = None


def _extend_stability(piece: SweepPiece, b: float, stable_to: float, ws: float):
    """Prove internal stability from ``stable_to`` up to ``b`` on boxes of their own (``ws`` wide,
    doubled after a proof, halved after a failure down to ``min_width``).

    Returns ``(stable_to, ws, ok)``; ``ok`` False: a box of ``min_width`` was not proven.
    """
    while stable_to < b:
        top = min(stable_to + ws, piece.alpha_hi)
        if prove_stability(piece.config, piece.loop, stable_to, top, piece.driver_scale, piece.method):
            stable_to, ws = top, min(2.0 * ws, piece.width)
        elif ws > piece.min_width:
            ws = max(0.5 * ws, piece.min_width)
        else:
            return stable_to, ws, False
    return stable_to, ws, True


def sweep_piece(piece: SweepPiece) -> PieceResult:
    """Map function: prove ``[alpha_lo, alpha_hi]`` of ``piece`` upwards with an adaptive box width.

    A proven box makes the next 1.5 times wider (up to ``width``), a box that is not proven is
    halved, down to ``min_width``; the sweep stops at a box that fails at ``min_width`` (or a
    witness, or internal stability not proven) or when the deadline ``until`` has passed.
    """
    lo, hi = piece.alpha_lo, piece.alpha_hi
    budget_s = None if piece.until is None else piece.until - time.time()
    t0 = time.perf_counter()
    if hi == lo:
        res = prove_box(piece.config, piece.loop, lo, lo, piece.theta_lo, piece.theta_hi, piece.driver_scale,
                        piece.max_evaluations, method=piece.method)
        return PieceResult(top=lo if res.status == "proven" else None, boxes=[res.to_dict()],
                           failure=None if res.status == "proven" else res.to_dict())
    a, w, boxes, failure = lo, min(piece.width, hi - lo), [], None
    stable_to, ws = lo, min(piece.width, hi - lo)     # internal stability: its own (wider) alpha boxes
    edges = None
    while a < hi:
        if budget_s is not None and time.perf_counter() - t0 > budget_s:
            failure = {"alpha_lo": float(a), "alpha_hi": float(min(a + w, hi)), "status": "budget spent"}
            break
        b = min(a + w, hi)
        if hi - b < 0.25 * piece.min_width:
            b = hi
        leaves: list = []
        res = prove_box(piece.config, piece.loop, a, b, piece.theta_lo, piece.theta_hi, piece.driver_scale,
                        piece.max_evaluations, stability=False, deadline=None if budget_s is None else t0 + budget_s,
                        theta_edges=edges, leaves=leaves, method=piece.method)
        if res.status == "proven" and piece.theta_hi > piece.theta_lo:   # the next box starts from this partition
            edges = [lo_ for lo_, _ in sorted(leaves)][1:]
        if res.status == "proven":
            stable_to, ws, ok = _extend_stability(piece, b, stable_to, ws)
            if not ok:
                res = BoxResult(a, b, piece.theta_lo, piece.theta_hi, "unstable", None, res.max_rho_mid,
                                res.evaluations)
        boxes.append(res.to_dict())
        if res.status == "proven":
            a = b
            w = min(1.5 * w, piece.width)
        elif res.status in ("witness", "unstable") or w <= piece.min_width:
            failure = res.to_dict()
            break
        else:
            w = max(0.5 * w, piece.min_width)
    return PieceResult(top=float(a) if a > lo or (failure is None and boxes) else None, boxes=boxes, failure=failure)


@dataclass(frozen=True)
class BandProof:
    """Result of :func:`prove_alpha_range`: what was proven, continuously in ``alpha_h``.

    Attributes
    ----------
    alpha_range : (float, float) or None
        ``[0, a]``: every ``alpha_h`` in it is proven (``None``: not even ``alpha_h = 0``) [-].
    theta_range : (float, float)
        Frequencies [rad/sample] of the claim.
    boxes : list of dict
        Every box evaluated (:class:`BoxResult`).
    failure : dict or None
        The first box above ``alpha_range`` that was not proven.
    seconds : float
        Wall time [s].
    evaluations : int
        Frequency evaluations over all boxes.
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


def _piece_edges(alpha_hi: float, chunks: int, spacing: str) -> np.ndarray:
    """Edges of the pieces of ``[0, alpha_hi]`` (``"top"``: equal steps in the square root of the
    distance to ``alpha_hi``)."""
    k = max(int(chunks), 1)
    if spacing == "top":
        edges = alpha_hi * (1.0 - (1.0 - np.arange(k + 1) / k) ** 2)
    else:
        edges = np.linspace(0.0, alpha_hi, k + 1)
    edges[0], edges[-1] = 0.0, alpha_hi
    return edges


def join_pieces(pieces, parts) -> tuple:
    """The claim of independent pieces, from 0 up to the first piece that stops early.

    Parameters
    ----------
    pieces : sequence of SweepPiece
        In increasing ``alpha``, adjacent.
    parts : sequence of PieceResult
        Their results, in the same order.

    Returns
    -------
    tuple
        ``(top, failure, boxes)``: ``[0, top]`` proven without a gap (``None``: not even 0), the
        first failure above it, and every box evaluated.
    """
    boxes, top, failure = [], None, None
    for piece, part in zip(pieces, parts):
        a, b = piece.alpha_lo, piece.alpha_hi
        boxes += part.boxes
        if failure is not None:
            continue
        if part.top is not None and (top is None and a == 0.0 or top is not None and top >= a):
            top = part.top
        if part.failure is not None or part.top is None or part.top < b:
            failure = part.failure or {"alpha_lo": a, "alpha_hi": b, "status": "not proven"}
    return top, failure, boxes


def prove_alpha_range(config: ControllerConfig, loop: LoopParams, alpha_hi: float, theta_lo: float,
                      theta_hi: float = math.pi, width: float | None = None, min_width: float = 2e-4,
                      driver_scale=None, mapper=map, max_evaluations: int = 4000,
                      budget_s: float | None = None, chunks: int = 1, spacing: str = "uniform",
                      method: str = "taylor-model") -> BandProof:
    """Cover ``[0, alpha_hi]`` by proven ``alpha`` boxes (an adaptive sweep upwards, :func:`sweep_piece`).

    Parameters
    ----------
    config : ControllerConfig
        Controller (constraints assumed inactive).
    loop : LoopParams
        Driver delay, V2V delay and actuator lag.
    alpha_hi : float
        Top of the range to prove [-].
    theta_lo, theta_hi : float
        Frequencies of the claim [rad/sample].
    width : float, optional
        The widest ``alpha`` box [-] (default 0.04 with Taylor models, 0.02 with balls).
    min_width : float
        The narrowest ``alpha`` box [-].
    driver_scale : optional
        As :func:`prove_box`.
    mapper : callable
        ``map``, or a distributed map with the same signature: it evaluates ``chunks`` independent
        pieces (:class:`SweepPiece`) with :func:`sweep_piece`.
    max_evaluations : int
        Budget of one box's :func:`certify_frequency`.
    budget_s : float, optional
        Bound [s] on the whole proof, all pieces together (a wall-clock deadline: pieces that
        start after it stop at once; the claim is then what was proven in time).
    chunks : int
        Independent pieces of ``[0, alpha_hi]``.
    spacing : str
        ``"uniform"`` pieces, or ``"top"``: pieces narrower towards ``alpha_hi`` (equal steps in
        the square root of the distance to it), where the boxes that a proof near ``alpha*``
        needs are narrower, so that the pieces take similar times.
    method : str
        One of :data:`METHODS`.

    Returns
    -------
    BandProof
        The largest ``[0, a]`` covered without a gap (:func:`join_pieces`).
    """
    require_flint()
    alpha_hi = check_range("alpha_hi", alpha_hi, 0.0, 1.0)
    if spacing not in ("uniform", "top"):
        raise ParameterError(f"spacing must be 'uniform' or 'top', got {spacing!r}")
    t0 = time.perf_counter()
    edges = _piece_edges(alpha_hi, chunks, spacing)
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    width = (0.04 if method == "taylor-model" else 0.02) if width is None else width
    until = None if budget_s is None else time.time() + budget_s
    pieces = [SweepPiece(config, loop, float(a), float(b), theta_lo, theta_hi, width, min_width, driver_scale,
                         max_evaluations, until, method)
              for a, b in zip(edges[:-1], edges[1:])]
    parts = list(mapper(sweep_piece, pieces))
    top, failure, boxes = join_pieces(pieces, parts)
    n_eval = sum(bx["evaluations"] for bx in boxes)
    log.debug("alpha range [0, %s] proven on theta in [%g, %g] (%d boxes)", top, theta_lo, theta_hi, len(boxes))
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
    """``alpha_star_band_proof`` of ``verify.json``: :func:`prove_alpha_range` up to ``alpha_target``.

    Parameters
    ----------
    config : ControllerConfig
        Controller.
    loop : LoopParams
        Driver delay, V2V delay and actuator lag.
    alpha_target : float or None
        The floating-point ``alpha*`` to prove up to [-]; ``None``: the float criterion already
        fails at ``alpha_h = 0``, nothing to prove.
    theta_lo, theta_hi : float
        Frequencies of the claim [rad/sample].
    **kw
        Options of :func:`prove_alpha_range`.

    Returns
    -------
    dict
        ``alpha_range`` (``[0, a]`` or ``None``), ``theta_range``, ``continuous_in_alpha``,
        ``method`` (a description), ``value`` (``a`` or ``None``) and ``detail``
        (:meth:`BandProof.to_dict`).
    """
    if alpha_target is None:
        return {"alpha_range": None, "theta_range": [theta_lo, theta_hi], "continuous_in_alpha": False,
                "method": "none: the floating-point criterion already fails at alpha_h = 0 (a witness), "
                          "so there is no alpha interval to prove", "value": None}
    bp = prove_alpha_range(config, loop, alpha_target, theta_lo, theta_hi, **kw)
    return {"alpha_range": None if bp.alpha_range is None else list(bp.alpha_range),
            "theta_range": [theta_lo, theta_hi], "continuous_in_alpha": bp.alpha_range is not None,
            "method": _METHOD_TEXT[kw.get("method", "taylor-model")],
            "value": None if bp.alpha_range is None else bp.alpha_range[1], "detail": bp.to_dict()}
