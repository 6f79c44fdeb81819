"""Inequality-constrained machine QP: the constraints (36)-(37) of the GMPC, enforced.

The condensed QP of :class:`~hm_controller.core.gmpc.CondensedGMPC` is solved with the constraints

* ``u_min <= u_{m,k} <= u_max`` (Eq. (37)), simple bounds;
* ``a_min <= alpha_h u_h + alpha_m u_m <= a_max`` on the fused acceleration (Eq. (6)) with the
  predicted human reaction ``u_h`` of Eq. (44), affine in ``U_m``;
* ``g_k >= gap_min`` and ``v_min <= v_k <= v_max`` on the predicted states ``k = 2 .. K``
  (Eq. (36)),

by DAQP, a dual active-set method (Arnström, Bemporad, Axehill 2022). The workspace is set up
once per authority sequence and updated in place while the authority is unchanged, so every
step is warm-started from the previous step's working set; when the authority changes the new
workspace is seeded with the previous active set shifted by one step (receding horizon).

Rows whose coefficients in ``U_m`` vanish are left out of the QP: no ``U_m`` can change them.
That is the gap of ``x_2`` (fixed by ``x_1``) and, when ``alpha_h = 1`` over the whole horizon,
every row. ``alpha_h = 1`` at one step is in general not enough: the machine still moves that step's fused
acceleration through the state, and the human anticipates its later commands (Theorem 1).

If the hard QP is infeasible (for example the predecessor brakes harder than the bounds let the
ego vehicle follow), the general constraints are softened with an exact L1 penalty on one slack
per constraint kind (gap [m], speed [m/s], fused acceleration [m/s^2]). If even that fails, the
machine commands full braking. The result never contains NaN.

The status is derived from the residuals of the returned prediction (:func:`residuals`,
:func:`violated_names`; :func:`hard_status`), so a result that violates a bound is never
``"optimal"``:

``"optimal"``
    The hard QP was solved and the prediction meets every bound: ``violated`` is empty.
``"unenforceable"``
    The hard QP was solved (the plan is optimal over what the machine can influence), but the
    prediction violates bounds that no ``U_m`` can change (rows left out of the QP, e.g. the
    fused-acceleration and gap bounds under ``alpha_h = 1`` over the horizon with a braking
    preview): ``violated`` is non-empty and names only such bounds.
``"softened"``
    The hard QP had no solution (or the solver failed): the general rows were relaxed with the
    slacks. ``violated`` names what the prediction violates -- what the slacks relaxed and any
    bound the machine cannot influence; it may be empty when the slacks needed are below
    :data:`VIOLATION_TOL`. The bounds on ``u_m`` (Eq. (37)) still hold.
``"fallback"``
    The softened QP failed too: full braking at ``u_min`` (:data:`FALLBACK_BRAKE` when ``u_min``
    is unbounded); ``violated`` names what that prediction violates.

``active`` names the constraints with a non-zero multiplier in the QP that was solved (empty for
``"fallback"``; for ``"softened"`` only the bounds on ``u_m``).
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass

import daqp
import numpy as np

from .gmpc import CondensedGMPC, Predictions
from .params import Constraints

__all__ = ["QPResult", "ConstraintMatrices", "ConstrainedGMPC", "STATUS_OPTIMAL",
           "STATUS_UNENFORCEABLE", "STATUS_SOFTENED", "STATUS_FALLBACK", "STATUSES", "ACTIVE_TOL",
           "VIOLATION_TOL", "RESIDUAL_NAMES", "residuals", "violated_names", "hard_status"]

log = logging.getLogger(__name__)

STATUS_OPTIMAL = "optimal"
STATUS_UNENFORCEABLE = "unenforceable"
STATUS_SOFTENED = "softened"
STATUS_FALLBACK = "fallback"
#: Every status (module docstring); their integer codes are ``HMC_STATUS_*`` of
#: fmu_src/core/hmc_core.h and :data:`hm_controller.sim.loop.STATUS_CODES`.
STATUSES = (STATUS_OPTIMAL, STATUS_UNENFORCEABLE, STATUS_SOFTENED, STATUS_FALLBACK)

#: A constraint counts as active when its multiplier exceeds this (DAQP's dual values).
ACTIVE_TOL = 1e-10
#: DAQP's representation of an absent bound.
DAQP_INF = 1e30
#: Primal feasibility tolerance given to DAQP (tight: results are compared to 1e-9).
PRIMAL_TOL = 1e-10
#: Quadratic weight on the slacks of the softened problem (keeps it strictly convex).
SLACK_QUAD = 1.0
#: Fallback braking when ``u_min`` is unbounded [m/s^2].
FALLBACK_BRAKE = -9.0
#: A constraint counts as violated when its residual exceeds this [m/s^2, m, m/s].
VIOLATION_TOL = 1e-7
#: The bounds in the row order of :func:`residuals`.
RESIDUAL_NAMES = ("u_min", "u_max", "a_min", "a_max", "gap_min", "v_min", "v_max")

_KIND_UNITS = {"a": "m/s^2", "gap": "m", "v": "m/s"}


@dataclass(frozen=True)
class QPResult:
    """Solution of one constrained machine QP.

    Attributes
    ----------
    U_m : ndarray (K-1,)
        Machine sequence [m/s^2].
    status : str
        ``"optimal"``, ``"unenforceable"``, ``"softened"`` or ``"fallback"`` (module docstring).
    active : tuple of str
        Names of the active constraints, e.g. ``"u_min[0]"``, ``"gap_min[4]"`` (index ``i`` is the
        paper's control step ``i + 1`` for ``u`` and state ``i + 2`` for gap and speed).
    violated : tuple of str
        Bounds the prediction violates by more than :data:`VIOLATION_TOL` (:func:`violated_names`
        of :func:`residuals`); empty exactly when the status is ``"optimal"`` or a
        ``"softened"``/``"fallback"`` prediction happens to meet every bound.
    iterations : int
        Active-set iterations.
    predictions : tuple or None
        ``(U_h, u, X)`` along ``U_m`` (human commands, fused plan [m/s^2], states [m/s, m]).
    lam_bounds, lam_rows : ndarray
        Multipliers of the simple bounds and of the general rows (positive: upper bound active,
        negative: lower bound active); ``lam_rows`` is empty when the unconstrained minimiser
        was feasible and the rows were never assembled (all multipliers zero).
    """

    U_m: np.ndarray
    status: str
    active: tuple
    violated: tuple
    iterations: int
    lam_bounds: np.ndarray
    lam_rows: np.ndarray
    predictions: tuple | None = None


@dataclass(frozen=True)
class ConstraintMatrices:
    """General constraint rows ``lo - Ap p <= A U <= hi - Ap p`` of the condensed QP.

    ``u_lo``/``u_hi`` are the simple bounds on ``U`` (length ``n``); ``names`` label the rows;
    ``dropped`` holds the bound names (``"a_min[3]"``, ``"a_max[3]"``, ``"gap_min[4]"``, as
    :func:`violated_names`) of the rows left out because the machine cannot influence them (their
    coefficients in ``U`` vanish).
    """

    A: np.ndarray
    Ap: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    kinds: tuple
    names: tuple
    u_lo: np.ndarray
    u_hi: np.ndarray
    dropped: frozenset = frozenset()

    @classmethod
    def build(cls, cond: CondensedGMPC, cons: Constraints) -> "ConstraintMatrices":
        """Assemble the constraint rows for one condensed QP.

        Rows the machine cannot influence (zero in ``U``) are left out: their violation, if any,
        is reported by :func:`residuals`.
        """
        n = cond.n
        blocks = []
        if math.isfinite(cons.a_min) or math.isfinite(cons.a_max):
            blocks.append(("a", cond.Uf_U, cond.Uf_p, cons.a_min, cons.a_max, "a"))
        if math.isfinite(cons.gap_min):
            blocks.append(("gap", cond.X_U[1:, 1, :], cond.X_p[1:, 1, :], cons.gap_min, math.inf, "gap_min"))
        if math.isfinite(cons.v_min) or math.isfinite(cons.v_max):
            blocks.append(("v", cond.V_U[1:], cond.V_p[1:], cons.v_min, cons.v_max, "v"))
        npar = cond.Fp.shape[1]
        rows_A, rows_p, lo, hi, kinds, names = [], [], [], [], [], []
        dropped = set()
        for kind, AU, Ap, lb, ub, label in blocks:
            live = (np.abs(AU) >= 1e-13).any(axis=1)
            if not live.all():
                rows_A.append(AU[live])
                rows_p.append(Ap[live])
                keep = np.flatnonzero(live).tolist()
                for i in np.flatnonzero(~live).tolist():
                    dropped.update(_bound_names(label, i))
            else:
                rows_A.append(AU)
                rows_p.append(Ap)
                keep = None
            nk = n if keep is None else len(keep)
            lo.append(np.full(nk, lb))
            hi.append(np.full(nk, ub))
            kinds.extend([kind] * nk)
            all_names = _row_names(label, n)
            names.extend(all_names if keep is None else [all_names[i] for i in keep])
        cat = (lambda xs, w: np.concatenate(xs) if xs else np.zeros((0, w)))
        return cls(A=cat(rows_A, n).reshape(-1, n), Ap=cat(rows_p, npar).reshape(-1, npar),
                   lo=np.concatenate(lo) if lo else np.zeros(0), hi=np.concatenate(hi) if hi else np.zeros(0),
                   kinds=tuple(kinds), names=tuple(names), u_lo=np.full(n, cons.u_min),
                   u_hi=np.full(n, cons.u_max), dropped=frozenset(dropped))

    @property
    def m(self) -> int:
        """Number of general rows."""
        return self.A.shape[0]

    def bounds(self, p: np.ndarray):
        """DAQP bounds ``(bupper, blower)`` for parameter vector ``p`` (simple bounds first).

        Absent bounds become ``+-DAQP_INF``.
        """
        shift = self.Ap @ p
        bu = np.concatenate([self.u_hi, self.hi - shift])
        bl = np.concatenate([self.u_lo, self.lo - shift])
        np.clip(bu, -DAQP_INF, DAQP_INF, out=bu)
        np.clip(bl, -DAQP_INF, DAQP_INF, out=bl)
        return bu, bl


def residuals(cons: Constraints, pred: Predictions) -> np.ndarray:
    """Residuals of the constraints (36)-(37) along a prediction: every feasibility test.

    Parameters
    ----------
    cons : Constraints
        The bounds (infinite bounds give ``-inf`` residuals).
    pred : Predictions
        Machine sequence, fused plan, states and speeds along it.

    Returns
    -------
    ndarray (7, K-1)
        Row ``j`` is the bound ``RESIDUAL_NAMES[j]``, column ``i`` the paper's control step
        ``i + 1`` (``u_min``, ``u_max``, ``a_min``, ``a_max``) or state ``i + 2`` (``gap_min``,
        ``v_min``, ``v_max``): ``lower - value`` or ``value - upper`` [m/s^2, m, m/s], positive
        where the bound is violated.
    """
    return _residuals(_residual_form(cons, pred.U_m.size), pred)


def _residuals(form, pred: Predictions) -> np.ndarray:
    """:func:`residuals` with the bounds in the form of :func:`_residual_form`."""
    sign, bound = form
    U, n = pred.U_m, pred.U_m.size
    g, v = pred.X[1:, 1], pred.v[1:]
    r = np.concatenate((U, U, pred.u, pred.u, g, v, v))
    r *= sign
    r -= bound
    return r.reshape(7, n)


@functools.lru_cache(maxsize=64)
def _residual_form(cons: Constraints, n: int):
    """``residuals = sign * values - bound`` for the stacked values of :func:`residuals` (cached)."""
    sign = np.repeat([-1.0, 1.0, -1.0, 1.0, -1.0, -1.0, 1.0], n)
    bound = np.repeat([-cons.u_min, cons.u_max, -cons.a_min, cons.a_max, -cons.gap_min, -cons.v_min,
                       cons.v_max], n)
    sign.flags.writeable = bound.flags.writeable = False
    return sign, bound


def violated_names(res: np.ndarray, tol: float = VIOLATION_TOL) -> tuple:
    """Names (``"a_max[3]"``, ``"gap_min[4]"``) of the residuals of :func:`residuals` above ``tol``."""
    bad = res > tol
    if not bad.any():
        return ()
    rows, cols = np.nonzero(bad)
    return tuple(f"{RESIDUAL_NAMES[j]}[{i}]" for j, i in zip(rows.tolist(), cols.tolist()))


def hard_status(violated: tuple, cm: ConstraintMatrices) -> str | None:
    """Status of a solved hard QP from the violations of its prediction.

    Parameters
    ----------
    violated : tuple of str
        :func:`violated_names` of the prediction's :func:`residuals`.
    cm : ConstraintMatrices
        The rows of the QP that was solved.

    Returns
    -------
    str or None
        ``"optimal"`` if nothing is violated, ``"unenforceable"`` if only bounds the machine
        cannot influence (``cm.dropped``) are, ``None`` if a row of the QP itself is violated:
        the solve did not meet its constraints and counts as failed (the caller softens).
    """
    if not violated:
        return STATUS_OPTIMAL
    if cm.dropped.issuperset(violated):
        return STATUS_UNENFORCEABLE
    return None


def _bound_names(label: str, i: int) -> tuple:
    """The bound names of row ``i`` of a block: ``("a_min[i]", "a_max[i]")``, ``("gap_min[i]",)``."""
    return (f"{label}[{i}]",) if label == "gap_min" else (f"{label}_min[{i}]", f"{label}_max[{i}]")


def _bound_name(row_name: str, upper: bool) -> str:
    """``"a[3]"`` -> ``"a_max[3]"`` / ``"a_min[3]"``; ``"gap_min[i]"`` is one-sided already."""
    if row_name.startswith("gap_min"):
        return row_name
    label, idx = row_name.split("[")
    return f"{label}_{'max' if upper else 'min'}[{idx}"


@functools.lru_cache(maxsize=64)
def _row_names(label: str, n: int) -> tuple:
    """``("label[0]", ..., "label[n-1]")``, cached."""
    return tuple(f"{label}[{i}]" for i in range(n))


def _active_names(lam_b, lam_r, cm: ConstraintMatrices) -> tuple:
    names = []
    for i in np.flatnonzero(np.abs(lam_b) > ACTIVE_TOL):
        names.append(f"u_max[{i}]" if lam_b[i] > 0 else f"u_min[{i}]")
    for j in np.flatnonzero(np.abs(lam_r) > ACTIVE_TOL):
        names.append(_bound_name(cm.names[j], upper=lam_r[j] > 0))
    return tuple(names)


class ConstrainedGMPC:
    """Constrained, warm-started solver of the condensed machine QP for one authority sequence.

    Holds the per-controller state (DAQP workspace, working set, explicit unconstrained law);
    the condensed QP itself is immutable and may be shared.

    Parameters
    ----------
    cond : CondensedGMPC
        The condensed QP (fixes the authority sequence).
    constraints : Constraints
        Bounds (36)-(37) and the fused-acceleration bounds.
    warm_sense : ndarray of int32, optional
        DAQP working-set flags to seed the first solve (from a previous authority sequence).
    """

    def __init__(self, cond: CondensedGMPC, constraints: Constraints, warm_sense=None):
        self.cond = cond
        self.constraints = constraints
        self._cm: ConstraintMatrices | None = None
        self._model = None
        self._warm = warm_sense
        self._sense_arr = None
        self._unconstrained = (not constraints.any)
        self._solves = 0
        self._explicit: np.ndarray | None = None
        self._form = _residual_form(constraints, cond.n)

    @property
    def cm(self) -> ConstraintMatrices:
        """The constraint rows (built on first need: a feasible unconstrained step needs none)."""
        if self._cm is None:
            self._cm = ConstraintMatrices.build(self.cond, self.constraints)
        return self._cm

    @property
    def _sense(self) -> np.ndarray:
        """DAQP working-set flags (simple bounds first), seeded from ``warm_sense`` if it fits."""
        if self._sense_arr is None:
            size = self.cond.n + self.cm.m
            w = self._warm
            self._sense_arr = (np.asarray(w, np.int32).copy() if w is not None and len(w) == size
                               else np.zeros(size, dtype=np.int32))
        return self._sense_arr

    @_sense.setter
    def _sense(self, value) -> None:
        self._sense_arr = value

    @property
    def n(self) -> int:
        """Number of decision variables."""
        return self.cond.n

    def unconstrained(self, p: np.ndarray) -> Predictions:
        """The unconstrained minimiser and its predictions.

        The first solve for an authority sequence back-substitutes the Cholesky factor for this
        ``p`` only; from the second on, the stacked explicit law (one matrix-vector product for
        the minimiser and all its predictions) is formed and used.
        """
        cond = self.cond
        self._solves += 1
        if self._explicit is None and self._solves >= 2:
            self._explicit = cond.explicit_law()
        if self._explicit is not None:
            y = self._explicit @ p
            n = cond.n
            return cond.split(y[:n], y[n:-n], y[-n:])
        return cond.predict(cond.solve_unconstrained(p), p)

    def shifted_sense(self) -> np.ndarray | None:
        """The current working set shifted by one step, to seed the next horizon (``None``: empty)."""
        if self._sense_arr is None or not self._sense_arr.any():
            return None
        n, m = self.n, self.cm.m
        s = self._sense
        out = np.zeros_like(s)
        out[:n - 1] = s[1:n]
        if m > 1:
            # general rows are blocks of consecutive steps per kind: shift within a block
            kinds = np.asarray(self.cm.kinds)
            same = kinds[:-1] == kinds[1:]
            out[n:n + m - 1] = np.where(same, s[n + 1:n + m], 0)
        return out

    def solve(self, p: np.ndarray) -> QPResult:
        """Solve the QP for parameter vector ``p`` (see :func:`~hm_controller.core.gmpc.param_vector`)."""
        cond = self.cond
        n = cond.n
        # Empty active set first: if the unconstrained minimiser is feasible it is the optimum
        # (KKT with zero multipliers), and no active-set iteration is needed.
        pred = self.unconstrained(p)
        if self._unconstrained or _residuals(self._form, pred).max() <= 0.0:
            if self._sense_arr is not None:
                self._sense_arr[:] = 0
            m = self._cm.m if self._cm is not None else 0
            return QPResult(pred.U_m, STATUS_OPTIMAL, (), (), 0, np.zeros(n), np.zeros(m),
                            (pred.U_h, pred.u, pred.X))
        cm = self.cm
        f = cond.Fp @ p
        bu, bl = cm.bounds(p)
        if self._model is None:
            self._model = daqp.Model()
            # DAQP keeps and may write the arrays it is set up with: give it its own Hessian
            setup_flag = self._model.setup(np.array(cond.H), f, cm.A if cm.m else np.zeros((0, n)), bu, bl,
                                           self._sense.copy())[0]
            if setup_flag < 0:      # DAQP detected infeasibility already while setting up
                flag, x, info = setup_flag, None, None
            else:
                self._model.settings = {"primal_tol": PRIMAL_TOL}
                x, _, flag, info = self._model.solve()
        else:
            self._model.update(f=f, bupper=bu, blower=bl)
            x, _, flag, info = self._model.solve()
        if flag == 1:
            pred = cond.predict(np.asarray(x, dtype=float), p)
            viol = violated_names(_residuals(self._form, pred))
            status = hard_status(viol, cm)
            if status is not None:
                lam = np.asarray(info["lam"], dtype=float)
                self._sense = np.where(lam > ACTIVE_TOL, 1, np.where(lam < -ACTIVE_TOL, 3, 0)).astype(np.int32)
                lam_b, lam_r = lam[:n], lam[n:]
                return QPResult(pred.U_m, status, _active_names(lam_b, lam_r, cm), viol,
                                int(info["iterations"]), lam_b, lam_r, (pred.U_h, pred.u, pred.X))
            log.debug("hard GMPC QP solution violates its own rows %s; softening", viol)
        else:
            log.debug("hard GMPC QP not solved (DAQP exitflag %d); softening", flag)
        self._model = None      # the workspace is in an unknown state: rebuild next time
        self._sense = np.zeros_like(self._sense)
        return self._solve_soft(p, f)

    def _solve_soft(self, p, f) -> QPResult:
        """Exact-penalty relaxation of the general rows, one slack per kind."""
        cond, cm = self.cond, self.cm
        n = cond.n
        kinds = sorted(set(cm.kinds))
        ns = len(kinds)
        rho = self.constraints.soft_penalty
        shift = cm.Ap @ p
        kind_idx = np.searchsorted(kinds, np.asarray(cm.kinds)) if cm.m else np.zeros(0, int)
        S = np.zeros((cm.m, ns))
        S[np.arange(cm.m), kind_idx] = 1.0
        up, dn = np.isfinite(cm.hi), np.isfinite(cm.lo)
        # upper rows: A U - s <= hi - shift;  lower rows: -A U - s <= -(lo - shift)
        A = np.vstack([np.hstack([cm.A[up], -S[up]]), np.hstack([-cm.A[dn], -S[dn]])])
        ub = np.concatenate([(cm.hi - shift)[up], -(cm.lo - shift)[dn]])
        H = np.zeros((n + ns, n + ns))
        H[:n, :n] = cond.H
        H[n:, n:] = SLACK_QUAD * np.eye(ns)
        fz = np.concatenate([f, np.full(ns, rho)])
        bu = np.concatenate([np.clip(cm.u_hi, -DAQP_INF, DAQP_INF), np.full(ns, DAQP_INF), ub])
        bl = np.concatenate([np.clip(cm.u_lo, -DAQP_INF, DAQP_INF), np.zeros(ns),
                             np.full(len(ub), -DAQP_INF)])
        x, _, flag, info = daqp.solve(H, fz, A, bu, bl, np.zeros(n + ns + len(ub), dtype=np.int32),
                                      primal_tol=PRIMAL_TOL)
        if flag == 1 and np.all(np.isfinite(x)):
            pred = cond.predict(np.asarray(x[:n], dtype=float), p)
            lam = np.asarray(info["lam"], dtype=float)
            viol = violated_names(_residuals(self._form, pred))
            active = tuple(f"u_max[{i}]" if lam[i] > 0 else f"u_min[{i}]"
                           for i in np.flatnonzero(np.abs(lam[:n]) > ACTIVE_TOL))
            slack = {k: float(x[n + i]) for i, k in enumerate(kinds)}
            log.info("GMPC softened: slacks %s", {k: f"{v:.3g} {_KIND_UNITS[k]}" for k, v in slack.items()})
            return QPResult(pred.U_m, STATUS_SOFTENED, active, viol, int(info["iterations"]),
                            lam[:n], np.zeros(cm.m), (pred.U_h, pred.u, pred.X))
        log.warning("softened GMPC QP failed (DAQP exitflag %d); full braking", flag)
        brake = self.constraints.u_min if math.isfinite(self.constraints.u_min) else FALLBACK_BRAKE
        pred = cond.predict(np.full(n, brake), p)
        return QPResult(pred.U_m, STATUS_FALLBACK, (), violated_names(_residuals(self._form, pred)), 0,
                        np.zeros(n), np.zeros(cm.m), (pred.U_h, pred.u, pred.X))
