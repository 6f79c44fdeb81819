"""Theorem 1: the human reaction function against the direct solution of the human's LQ QP."""

import numpy as np
import pytest
from conftest import random_weights

from hm_controller import PairModel, human_reaction
from hm_controller.core.reference import human_M, human_reaction_reference


def human_qp_direct(model, alpha, w, x1, U_m):
    """Solve Eqs. (13)-(16) directly: condense over U_h and solve the normal equations."""
    n = alpha.size
    A, B = model.A, model.B
    XU = np.zeros((n + 1, 2, n))
    Xc = np.zeros((n + 1, 2))
    Xc[0] = x1
    for i in range(n):
        XU[i + 1] = A @ XU[i]
        XU[i + 1][:, i] += alpha[i] * B
        Xc[i + 1] = A @ Xc[i] + (1 - alpha[i]) * B * U_m[i]
    xr = np.array([0.0, w.gap_ref])
    H = w.r * np.eye(n)
    f = np.zeros(n)
    for k in range(1, n + 1):
        Q = w.Q_terminal if k == n else w.Q
        H += XU[k].T @ Q @ XU[k]
        f += XU[k].T @ Q @ (Xc[k] - xr)
    return np.linalg.solve(H, -f)


@pytest.mark.parametrize("K", [2, 3, 10, 40])
@pytest.mark.parametrize("varying", [False, True])
def test_reaction_equals_direct_qp(rng, K, varying):
    for _ in range(10):
        model = PairModel(rng.uniform(0.02, 0.5))
        w = random_weights(rng, "human")
        alpha = rng.uniform(0, 1, K - 1) if varying else np.full(K - 1, rng.uniform(0, 1))
        U_m = rng.normal(scale=2.0, size=K - 1)
        x1 = np.array([rng.normal(), rng.uniform(2, 50)])
        react = human_reaction(model, alpha, w, K)
        _, U_h = react.rollout(x1, U_m)
        direct = human_qp_direct(model, alpha, w, x1, U_m)
        assert np.max(np.abs(U_h - direct)) < 1e-9 * max(1.0, np.max(np.abs(direct)))


def test_first_command_with_preview(rng):
    """With a preview only u_{h,1} coincides with the human's own (preview-free) plan."""
    K, model, w = 15, PairModel(0.1), random_weights(rng, "human")
    alpha = rng.uniform(0.1, 0.9, K - 1)
    react = human_reaction(model, alpha, w, K)
    U_m, x1 = rng.normal(size=K - 1), np.array([0.3, 12.0])
    _, with_prev = react.rollout(x1, U_m, a_p=rng.normal(size=K - 1))
    direct = human_qp_direct(model, alpha, w, x1, U_m)
    assert with_prev[0] == pytest.approx(direct[0], abs=1e-10)
    assert np.max(np.abs(with_prev[1:] - direct[1:])) > 1e-6


def test_M_vanishes(rng):
    for K in (2, 5, 60):
        react = human_reaction(PairModel(0.1), rng.uniform(0, 1, K - 1), random_weights(rng, "h"), K)
        assert np.max(np.abs(human_M(react))) < 1e-12


def test_printed_recursion_matches_affine_map(rng):
    """Eq. (26) as printed (with M) applied to a concrete U_m gives the S_{h,k} = T_k F_{k+1} of
    Eq. (22) that the reaction function carries as L U_m - P_h u_m + g ell (Eq. (18))."""
    K, model, w = 12, PairModel(0.1), random_weights(rng, "human")
    alpha = rng.uniform(0, 1, K - 1)
    react = human_reaction(model, alpha, w, K)
    U_m = rng.normal(size=K - 1)
    xr = np.array([0.0, w.gap_ref])
    F = -w.Q_terminal @ xr
    Fs = [F]
    M = human_M(react)
    for i in range(K - 2, -1, -1):
        Bm = (1 - alpha[i]) * model.B
        MN = M[i] + react.N[i].T
        F = -w.Q @ xr + MN @ (react.D[i + 1] @ Bm * U_m[i]) + MN @ F
        Fs.append(F)
    Fs = np.array(Fs[::-1])
    S = np.einsum("ij,ij->i", react.T_h, Fs[1:])
    assert np.max(np.abs(S - (react.L @ U_m - react.P_h * U_m + w.gap_ref * react.ell))) < 1e-10


def test_full_human_authority_ignores_machine(rng):
    K = 10
    react = human_reaction(PairModel(0.1), 1.0, random_weights(rng, "h"), K)
    assert np.max(np.abs(react.L)) < 1e-15


def test_zero_human_authority_gives_zero_command(rng):
    K = 10
    react = human_reaction(PairModel(0.1), 0.0, random_weights(rng, "h"), K)
    _, U_h = react.rollout([1.0, 5.0], rng.normal(size=K - 1))
    assert np.max(np.abs(U_h)) == 0.0


@pytest.mark.parametrize("K", [2, 3, 17, 101])
def test_fast_recursion_equals_reference(rng, K):
    """The scalar/triangular-solve production recursion equals the printed 2x2 form."""
    model, w = PairModel(rng.uniform(0.02, 0.4)), random_weights(rng, "human")
    alpha = rng.uniform(0, 1, K - 1)
    fast, ref = human_reaction(model, alpha, w, K), human_reaction_reference(model, alpha, w, K)
    for name in ("K_h", "P_h", "H_h", "T_h", "D", "N", "M", "L", "ell"):
        a = human_M(fast) if name == "M" else getattr(fast, name)
        b = getattr(ref, name)
        assert a.shape == b.shape
        assert np.max(np.abs(a - b), initial=0.0) <= 1e-10 * max(1.0, np.max(np.abs(b), initial=0.0)), name
