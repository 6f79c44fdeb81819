"""The closed-loop follower of ``docs/simulation_loop.md`` as a discrete-time LTI system.

For a constant authority ``alpha_h`` and no active constraint, the receding-horizon shared
controller is the explicit linear law ``U_m = gain @ p`` of
:class:`hm_controller.core.gmpc.CondensedGMPC` (Theorem 2 without inequality constraints, the
condensed form of the KKT system (61)); the predicted human command ``u_{h,1}`` (Theorem 1,
Eq. (44)) and the broadcast plan (the predicted fused accelerations, Eq. (6)) are linear in ``p``
as well. The gains are taken from ``CondensedGMPC`` (``gain``, ``Uh_U``, ``Uh_p``, ``Uf_U``,
``Uf_p``); nothing of the controller is re-derived here.

One control step of CAV ``i`` (docs/simulation_loop.md, Jacobi coupling):

* preview ``= shift_plan(P_{i-1}(k-d), age=d, n=K-1)`` (V2V delay ``d`` steps, hold-last padding);
* driver ``u_drv(k) = u_h_pred(k-r)`` (the MPC human, reaction delay ``r`` steps);
* fused ``u(k) = alpha_h u_drv(k) + (1 - alpha_h) u_m(k)`` (Eq. (6));
* actuator ``a(k+1) = a(k) + (dt/tau_a)(u(k) - a(k))`` (``a(k+1) = u(k)`` for ``tau_a = 0``), no
  saturation;
* vehicle ``x(k+1) = x(k) + dt v(k)``, ``v(k+1) = v(k) + dt a(k+1)`` (no clip at zero speed).

Signals (``n = K - 1``)
-----------------------
State ``s = [dv, g, a, h_1 .. h_r, P^(1) .. P^(d)]``: ``dv = v_{i-1} - v_i`` [m/s], gap ``g`` [m],
actuator acceleration ``a(k)`` [m/s^2], the driver's delay line ``h_j = u_h_pred(k-j)`` [m/s^2]
and the V2V queue ``P^(j) = P_{i-1}(k-j)`` (``n`` values each) [m/s^2]. With a time-headway
machine (``config.machine.headway > 0``, docs/conventions.md, section 8.3) the law depends on the
own speed and the state gains it as a last entry, ``s = [..., v]`` with ``v(k+1) = v(k) + dt a(k+1)``
(``FollowerLTI.speed_index``). ``A`` then has one eigenvalue exactly 1, the cruise-speed mode: the
predecessor's speed ``dv + v`` integrates ``a_in`` whatever the follower does (a line of
equilibria, one gap per cruise speed); :meth:`FollowerLTI.poles` leaves it out
(docs/conventions.md, section 9).

Input ``w = [P_{i-1}(k) (n values), a_{i-1}(k)]``: the predecessor's broadcast plan at step ``k``
and its acceleration in the *velocity-increment* convention ``a(k) = (v(k+1) - v(k))/dt`` [m/s^2]
(for the leader this is exactly ``a_0(k)`` of docs/simulation_loop.md item 7; for a CAV it is the
actuator state ``a(k+1)``).

Output ``y = [P_i(k) (n values), a_i(k)]`` in the same convention, so followers chain:
``y`` of CAV ``i`` is ``w`` of CAV ``i+1``. Monitor outputs (``MONITORS``) give the gap, ``dv``,
``u_m``, ``u_h_pred``, the fused ``u`` and the actuator state ``a(k)``.

The law is affine (the gap references ``g_h^ref``, ``g_m^ref`` enter ``p``): the constant part is
kept in ``e_x`` and ``e_y``, so that ``s(k+1) = A s + B w + e_x``, ``y = C s + D w + e_y``. The
frequency responses use ``(A, B, C, D)`` only (deviations from an equilibrium).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import control
import numpy as np

from hm_controller.core.controller import ControllerConfig, condensed_cached
from hm_controller.core.dynamics import fuse
from hm_controller.core.gmpc import P_AP, P_DV, P_GAP, P_GH, P_GM, P_V
from hm_controller.core.human import alpha_sequence
from hm_controller.validation import ParameterError, check_int_range, check_nonnegative, check_range

__all__ = ["LoopParams", "FollowerLTI", "follower_lti", "MONITORS", "shift_matrix", "loop_from_preset"]

log = logging.getLogger(__name__)

#: Names of the monitor outputs, in order.
MONITORS = ("gap", "dv", "u_m", "u_h_pred", "u", "a_state")

#: A column of the closed-loop law on the own speed larger than this, without a time headway, means a
#: speed-dependent controller that the relative-state model cannot represent.
SPEED_COLUMN_TOL = 1e-12


@dataclass(frozen=True)
class LoopParams:
    """Parameters of the per-step loop around the controller (docs/simulation_loop.md).

    Parameters
    ----------
    driver_delay : int
        Driver reaction delay ``r`` [steps], >= 0 (``r = round(tau_r/dt)``).
    v2v_delay : int
        V2V delay ``d`` [steps], >= 0 (the simulator uses ``d >= 1``).
    tau_a : float
        Actuator lag [s], >= 0 (0: the command acts at the next step, the double integrator).
    """

    driver_delay: int = 8
    v2v_delay: int = 1
    tau_a: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "driver_delay", check_int_range("driver_delay", self.driver_delay, 0))
        object.__setattr__(self, "v2v_delay", check_int_range("v2v_delay", self.v2v_delay, 0))
        object.__setattr__(self, "tau_a", check_nonnegative("tau_a", self.tau_a))


def shift_matrix(n: int, age: int) -> np.ndarray:
    """Matrix ``S`` with ``S @ plan == shift_plan(plan, age, n)`` for a plan of length ``n``.

    Row ``j`` picks element ``min(j + age, n - 1)`` (shift by ``age`` steps, hold the last value).
    """
    S = np.zeros((n, n))
    S[np.arange(n), np.minimum(np.arange(n) + age, n - 1)] = 1.0
    return S


@dataclass(frozen=True)
class FollowerLTI:
    """One follower as ``s(k+1) = A s + B w + e_x``, ``y = C s + D w + e_y`` (see module doc).

    Attributes
    ----------
    A, B, C, D : ndarray
        Chain realisation: ``ns`` states, ``n + 1`` inputs, ``n + 1`` outputs.
    e_x, e_y : ndarray
        Affine parts from the gap references [m/s, m, m/s^2].
    Cm, Dm, e_m : ndarray
        Monitor outputs (``MONITORS``).
    speed_index : int or None
        Index of the own speed ``v`` [m/s] in the state (the last one) when the law depends on
        it (time-headway machine), else ``None``.
    dt : float
        Control interval [s].
    """

    config: ControllerConfig
    alpha_h: float
    loop: LoopParams
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    e_x: np.ndarray
    e_y: np.ndarray
    Cm: np.ndarray
    Dm: np.ndarray
    e_m: np.ndarray
    speed_index: int | None = None
    _ss: object = field(default=None, repr=False, compare=False)

    @property
    def dt(self) -> float:
        """Control interval [s]."""
        return self.config.dt

    @property
    def n(self) -> int:
        """Plan length ``K - 1``."""
        return self.config.horizon - 1

    @property
    def nstates(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    def statespace(self) -> control.StateSpace:
        """The chain realisation as a discrete-time ``control.StateSpace`` (``dt`` [s])."""
        if self._ss is None:
            n = self.n
            names_w = [f"plan_in[{j}]" for j in range(n)] + ["a_in"]
            names_y = [f"plan[{j}]" for j in range(n)] + ["a"]
            ss = control.ss(self.A, self.B, self.C, self.D, self.dt, inputs=names_w, outputs=names_y,
                            name=f"follower_alpha_h_{self.alpha_h:.6f}".replace(".", "p"))
            object.__setattr__(self, "_ss", ss)
        return self._ss

    def poles(self) -> np.ndarray:
        """Closed-loop poles [-]: the eigenvalues of ``A``, without the cruise-speed mode.

        With a speed state (:attr:`speed_index`) ``w = e_dv + e_v`` satisfies ``w^T A = w^T``
        exactly (the predecessor's speed ``v_{i-1} = dv + v`` integrates ``a_in``): in the
        coordinates with ``v`` replaced by ``dv + v`` the last row of ``A`` is ``e^T``, so ``A`` is
        block triangular and its eigenvalues are those of the leading block (the relative
        dynamics, returned) and that exact 1 (left out).
        """
        if self.speed_index is None:
            return np.linalg.eigvals(self.A)
        iv = self.speed_index
        T = np.eye(self.nstates)
        T[iv, 0] = 1.0                      # s' = T s: the speed entry becomes dv + v
        Ti = np.eye(self.nstates)
        Ti[iv, 0] = -1.0
        Ap = T @ self.A @ Ti
        keep = np.arange(self.nstates) != iv
        return np.linalg.eigvals(Ap[np.ix_(keep, keep)])

    def is_stable(self, margin: float = 0.0) -> bool:
        """True if every pole lies strictly inside the circle of radius ``1 - margin``."""
        return bool(np.max(np.abs(self.poles())) < 1.0 - margin)

    def initial_state(self, dv: float, gap: float, a: float = 0.0, plan_in=None,
                      speed: float = 0.0) -> np.ndarray:
        """State at step 0 with the delay lines filled as the simulator fills them.

        The V2V queue holds ``plan_in``, the predecessor's plan stamped at step ``-d`` (as
        :func:`hm_controller.sim.engines.python.simulate_platoon` treats its ``initial_plans``): at a
        step ``k < d`` it is used with age ``k + d``, so slot ``P^(j)`` starts as
        ``shift_plan(plan_in, d - j)``. The driver's delay line holds ``u_h_pred(0)``
        (docs/simulation_loop.md: "before step r the driver outputs its value at step 0").

        Parameters
        ----------
        dv : float
            ``v_{i-1} - v_i`` [m/s].
        gap : float
            Gap [m].
        a : float
            Actuator acceleration [m/s^2].
        plan_in : array_like (n,), optional
            Predecessor's plan in the V2V queue before step 0 [m/s^2] (zeros if ``None``).
        speed : float
            Own speed [m/s] (the state entry :attr:`speed_index`; ignored without it).
        """
        n, r, d = self.n, self.loop.driver_delay, self.loop.v2v_delay
        P0 = np.zeros(n) if plan_in is None else np.asarray(plan_in, float)
        s = np.zeros(self.nstates)
        s[0], s[1], s[2] = dv, gap, a
        if self.speed_index is not None:
            s[self.speed_index] = speed
        for j in range(1, d + 1):
            s[3 + r + (j - 1) * n:3 + r + j * n] = shift_matrix(n, d - j) @ P0
        w0 = np.concatenate([P0, [0.0]])
        if r:
            # u_h_pred(0) does not depend on the driver's delay line
            uh0 = self.monitor(s, w0)[MONITORS.index("u_h_pred")]
            s[3:3 + r] = uh0
        return s

    def step(self, s, w):
        """One step: returns ``(s(k+1), y(k))``."""
        return self.A @ s + self.B @ w + self.e_x, self.C @ s + self.D @ w + self.e_y

    def monitor(self, s, w) -> np.ndarray:
        """Monitor outputs ``MONITORS`` at one step [m, m/s, m/s^2 ...]."""
        return self.Cm @ s + self.Dm @ w + self.e_m

    def simulate(self, s0, W):
        """Run the affine model from ``s0`` with inputs ``W`` (shape (N, n+1)).

        Returns
        -------
        Y : ndarray (N, n+1)
            Chain outputs (own plan and acceleration) [m/s^2].
        M : ndarray (N, len(MONITORS))
            Monitor outputs.
        S : ndarray (N+1, ns)
            States.
        """
        W = np.asarray(W, float)
        N = W.shape[0]
        S = np.empty((N + 1, self.nstates))
        S[0] = s0
        Y = np.empty((N, self.n + 1))
        M = np.empty((N, len(MONITORS)))
        for k in range(N):
            M[k] = self.monitor(S[k], W[k])
            S[k + 1], Y[k] = self.step(S[k], W[k])
        return Y, M, S


def follower_lti(config: ControllerConfig, alpha_h: float, loop: LoopParams | None = None) -> FollowerLTI:
    """Build the closed-loop follower for a constant ``alpha_h`` (see the module docstring).

    The gains are those of the unconstrained Theorem 2 law ``U_m = gain @ p`` and of the predicted
    human reaction (Theorem 1, Eq. (44)) and fused plan (Eq. (6)) of
    :func:`hm_controller.core.controller.condensed_cached`.

    Parameters
    ----------
    config : ControllerConfig
        Controller configuration (its constraints are ignored: assumed inactive).
    alpha_h : float
        Constant human share [-] in [0, 1].
    loop : LoopParams, optional
        Driver delay, V2V delay and actuator lag; default ``LoopParams()``.

    Returns
    -------
    FollowerLTI
    """
    if not isinstance(config, ControllerConfig):
        raise ParameterError(f"config must be a ControllerConfig, got {type(config).__name__}")
    alpha_h = check_range("alpha_h", alpha_h, 0.0, 1.0)
    loop = LoopParams() if loop is None else loop
    if not isinstance(loop, LoopParams):
        raise ParameterError(f"loop must be a LoopParams, got {type(loop).__name__}")
    cond = condensed_cached(config, alpha_sequence(alpha_h, config.horizon))
    n = cond.n
    dt = config.dt
    r, d, tau = loop.driver_delay, loop.v2v_delay, loop.tau_a
    beta = 1.0 if tau == 0.0 else dt / tau

    # Closed-loop rows over p (Theorem 2 law substituted into Eq. (44) and Eq. (6)).
    G = cond.gain
    row_um = G[0]
    row_uh = cond.Uh_U[0] @ G + cond.Uh_p[0]
    rows_plan = cond.Uf_U @ G + cond.Uf_p
    speed_col = max(abs(row_um[P_V]), abs(row_uh[P_V]), np.max(np.abs(rows_plan[:, P_V])))
    with_speed = config.machine.has_headway
    if not with_speed and speed_col > SPEED_COLUMN_TOL:
        raise ParameterError(f"the controller depends on the own speed (|column| = {speed_col:.3g}) "
                             f"without a time headway; the follower model cannot represent it")

    # Affine maps of every quantity over z = [s, w, 1].
    ns = 3 + r + d * n + (1 if with_speed else 0)
    nw = n + 1
    nz = ns + nw + 1
    I_DV, I_G, I_A, I_H = 0, 1, 2, 3
    I_P = 3 + r
    I_V = 3 + r + d * n                     # own speed (only with a time headway)
    I_W = ns
    I_AIN = ns + n
    I_ONE = ns + nw
    gh, gm = config.human.gap_ref, config.machine.gap_ref
    # p as a matrix over z
    Pz = np.zeros((P_AP + n, nz))
    Pz[P_DV, I_DV] = 1.0
    Pz[P_GAP, I_G] = 1.0
    Pz[P_GH, I_ONE] = gh
    Pz[P_GM, I_ONE] = gm
    if with_speed:
        Pz[P_V, I_V] = 1.0
    Sd = shift_matrix(n, d)
    if d == 0:
        Pz[P_AP:, I_W:I_W + n] = Sd
    else:
        src = I_P + (d - 1) * n
        Pz[P_AP:, src:src + n] = Sd
    z_um = row_um @ Pz
    z_uh = row_uh @ Pz
    z_plan = rows_plan @ Pz
    z_drv = np.zeros(nz)
    if r == 0:
        z_drv = z_uh.copy()
    else:
        z_drv[I_H + r - 1] = 1.0
    z_u = fuse(z_drv, z_um, alpha_h)
    z_anext = beta * z_u
    z_anext[I_A] += 1.0 - beta
    # next state
    Nz = np.zeros((ns, nz))
    Nz[I_DV] = -dt * z_anext
    Nz[I_DV, I_DV] += 1.0
    Nz[I_DV, I_AIN] += dt
    Nz[I_G, I_G] = 1.0
    Nz[I_G, I_DV] = dt
    Nz[I_A] = z_anext
    if r:
        Nz[I_H] = z_uh
        for j in range(1, r):
            Nz[I_H + j, I_H + j - 1] = 1.0
    if d:
        Nz[I_P:I_P + n, I_W:I_W + n] = np.eye(n)
        for j in range(1, d):
            Nz[I_P + j * n:I_P + (j + 1) * n, I_P + (j - 1) * n:I_P + j * n] = np.eye(n)
    if with_speed:
        Nz[I_V] = dt * z_anext              # v(k+1) = v(k) + dt a(k+1)
        Nz[I_V, I_V] += 1.0
    Yz = np.vstack([z_plan, z_anext])
    e_g = np.zeros(nz)
    e_g[I_G] = 1.0
    e_dv = np.zeros(nz)
    e_dv[I_DV] = 1.0
    e_a = np.zeros(nz)
    e_a[I_A] = 1.0
    Mz = np.vstack([e_g, e_dv, z_um, z_uh, z_u, e_a])
    sl_s, sl_w = slice(0, ns), slice(I_W, I_W + nw)
    return FollowerLTI(config=config, alpha_h=alpha_h, loop=loop,
                       A=Nz[:, sl_s], B=Nz[:, sl_w], C=Yz[:, sl_s], D=Yz[:, sl_w],
                       e_x=Nz[:, I_ONE], e_y=Yz[:, I_ONE],
                       Cm=Mz[:, sl_s], Dm=Mz[:, sl_w], e_m=Mz[:, I_ONE],
                       speed_index=I_V if with_speed else None)


def loop_from_preset(preset) -> LoopParams:
    """Driver delay [steps], V2V delay [steps] and actuator lag [s] of a preset."""
    return LoopParams(driver_delay=preset.reaction_steps, v2v_delay=preset.v2v_delay,
                      tau_a=preset.actuator_lag)
