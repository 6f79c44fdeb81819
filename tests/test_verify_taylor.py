"""Taylor models in alpha_h (verification/proofs/taylor.py) against the float chain and exact arithmetic."""

import math

import numpy as np
import pytest

pytest.importorskip("flint")

from flint import arb, arb_mat  # noqa: E402

from hm_controller.core.controller import condensed_cached  # noqa: E402
from hm_controller.core.human import alpha_sequence  # noqa: E402
from hm_controller.studies.presets import get_preset  # noqa: E402
from hm_controller.validation import ParameterError  # noqa: E402
from hm_controller.verification.proofs import sweep  # noqa: E402
from hm_controller.verification.proofs import taylor as tp  # noqa: E402
from hm_controller.verification.proofs.intervals import midpoint  # noqa: E402
from hm_controller.verification.agreement import loop_from_preset  # noqa: E402
from hm_controller.verification.frequency import excitation_theta, response_at  # noqa: E402
from hm_controller.verification.lti import follower_lti  # noqa: E402


def _poly(M, t):
    """Midpoint polynomial of a TMat at t and its allowance (remainder + coefficient radii)."""
    val = sum(midpoint(C) * t ** k for k, C in enumerate(M.C))
    rad = M.R + sum(np.array([[float(x.rad()) for x in r] for r in C.tolist()]) * abs(t) ** k
                    for k, C in enumerate(M.C))
    return val, rad


@pytest.mark.parametrize("name,box", [("headway", (0.28, 0.32)), ("headway", (0.5, 0.54)), ("paper", (0.1, 0.14))])
def test_taylor_models_contain_the_float_chain(name, box):
    """A, B, C, D and the gain of the float chain (CondensedGMPC, follower_lti) lie in the models at
    every sampled alpha of the box; the remainders are tiny against a plain ball chain's radii."""
    p = get_preset(name)
    cfg, loop = p.controller, loop_from_preset(p)
    A, B, C, D, gain = tp.chain_models(cfg, loop, *box, degree=8)
    c = 0.5 * (box[0] + box[1])
    for a in np.linspace(*box, 7):
        f = follower_lti(cfg, a, loop)
        g = condensed_cached(cfg, alpha_sequence(a, cfg.horizon)).gain
        for M, X in ((A, f.A), (B, f.B), (C, f.C), (D, f.D), (gain, g)):
            val, rad = _poly(M, a - c)
            assert np.all(np.abs(val - X) <= rad + 1e-11 * (1 + np.abs(X)))
    assert max(M.radius() for M in (A, B, C, D)) < 1e-6


def test_scalar_arithmetic_encloses_exact_values():
    tp.domain(0.1, 4)
    t = tp.TM([arb(0), arb(1), arb(0), arb(0), arb(0)])
    f = (3 - t) / (1 + 2 * t + t * t * t) + t * t * 0.5
    for x in np.linspace(-0.1, 0.1, 9):
        exact = (3 - x) / (1 + 2 * x + x ** 3) + 0.5 * x * x
        p = sum(float(c.mid()) * x ** k for k, c in enumerate(f.c))
        assert abs(p - exact) <= f.r + 1e-13
    assert 0 < f.r < 1e-2
    with pytest.raises(ZeroDivisionError):
        1 / (t * 1.0 + 0.05)                # the divisor vanishes at t = -0.05 inside the domain
    with pytest.raises(ParameterError, match="degree"):
        tp.domain(0.1, 0)


def test_solve_encloses_the_exact_solution():
    """X = -H(t)^{-1} F(t) for an affine H(t) and F(t): the model holds the exact solution."""
    rng = np.random.default_rng(3)
    tp.domain(0.05, 5)
    n = 6
    H0 = rng.normal(size=(n, n))
    H0 = H0 @ H0.T + n * np.eye(n)
    H1, F0, F1 = rng.normal(size=(n, n)), rng.normal(size=(n, 2)), rng.normal(size=(n, 2))

    def tmat(M0, M1):
        return tp.TMat([arb_mat(M0.tolist()), arb_mat(M1.tolist())] + [arb_mat(*M0.shape)] * 4, np.zeros(M0.shape))
    X = tmat(H0, H1).solve_neg(tmat(F0, F1))
    for x in np.linspace(-0.05, 0.05, 7):
        exact = -np.linalg.solve(H0 + x * H1, F0 + x * F1)
        val, rad = _poly(X, x)
        assert np.all(np.abs(val - exact) <= rad + 1e-12)
    assert X.radius() < 1e-3


def test_headway_band_box_is_proven_and_agrees_with_the_dense_grid():
    """An alpha box of the headway preset near alpha = 0.5 is proven over [theta_lo, pi], and the
    float rho sampled inside it is below 1 everywhere."""
    p = get_preset("headway")
    cfg, loop = p.controller, loop_from_preset(p)
    res = sweep.prove_box(cfg, loop, 0.5, 0.52, 0.03, math.pi, method="taylor-model")
    assert res.status == "proven", res
    th = np.linspace(0.03, math.pi, 400)
    for a in (0.5, 0.51, 0.52):
        G = response_at(follower_lti(cfg, a, loop), th)
        assert max(float(np.max(np.abs(np.linalg.eigvals(g)))) for g in G) < 1.0


def test_a_box_across_alpha_star_is_not_proven():
    """At the paper's Case 2 frequency a box across the float alpha* (0.3325) is not proven."""
    p = get_preset("paper")
    cfg, loop = p.controller, loop_from_preset(p)
    th0 = excitation_theta(p.case2.period, p.dt)
    assert sweep.prove_box(cfg, loop, 0.33, 0.34, th0, th0, method="taylor-model").status != "proven"
    assert sweep.prove_box(cfg, loop, 0.2, 0.24, th0, th0, method="taylor-model").status == "proven"
    with pytest.raises(ParameterError, match="method"):
        sweep.prove_box(cfg, loop, 0.2, 0.24, th0, th0, method="nope")
