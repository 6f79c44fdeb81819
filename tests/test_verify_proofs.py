"""Proofs over alpha intervals (verification/proofs/balls.py, sweep.py) and the sampled robust alpha*
(verification/robust.py) against the float chain."""

import numpy as np
import pytest

pytest.importorskip("flint")

from hm_controller.core.controller import condensed_cached  # noqa: E402
from hm_controller.core.human import alpha_sequence  # noqa: E402
from hm_controller.studies.presets import get_preset  # noqa: E402
from hm_controller.verification import robust  # noqa: E402
from hm_controller.verification.proofs import balls, sweep  # noqa: E402
from hm_controller.verification.proofs.intervals import norm_upper  # noqa: E402
from hm_controller.verification.agreement import loop_from_preset  # noqa: E402
from hm_controller.verification.bounds import band_sup  # noqa: E402
from hm_controller.verification.frequency import excitation_theta, response_at  # noqa: E402
from hm_controller.verification.lti import follower_lti  # noqa: E402


@pytest.fixture(scope="module", params=["paper", "headway"])
def setup(request):
    p = get_preset(request.param)
    return p, p.controller, loop_from_preset(p)


def _contains(M, X):
    rows = M.tolist()
    return all(rows[i][j].contains(float(X[i, j])) for i in range(X.shape[0]) for j in range(X.shape[1]))


@pytest.mark.parametrize("box", [(0.2, 0.2), (0.19, 0.21), (0.5, 0.5005)])
def test_balls_contain_float_gains_and_matrices(setup, box):
    """The float gains and (A, B, C, D) at points of the interval lie in the balls."""
    _, cfg, loop = setup
    b = balls.ball_lti(cfg, box, loop)
    for a in sorted({box[0], 0.5 * (box[0] + box[1]), box[1]}):
        f = follower_lti(cfg, a, loop)
        for M, X in zip((b.A, b.B, b.C, b.D), (f.A, f.B, f.C, f.D)):
            assert _contains(M, X)
        if box[0] == box[1]:
            gain = condensed_cached(cfg, alpha_sequence(a, cfg.horizon)).gain
            assert _contains(b.gain, gain)


def test_ball_response_contains_float_response(setup):
    """G(z) of the ball system (at one alpha, one theta) contains the float resolvent response."""
    from flint import acb_mat
    _, cfg, loop = setup
    b = balls.ball_lti(cfg, 0.3, loop)
    th = 0.2
    R = balls.resolvent(b.A, th)
    G = acb_mat(b.C) * R * acb_mat(b.B) + acb_mat(b.D)
    Gf = response_at(follower_lti(cfg, 0.3, loop), [th])[0]
    rows = G.tolist()
    assert all(rows[i][j].contains(complex(Gf[i, j])) for i in range(Gf.shape[0]) for j in range(Gf.shape[1]))


def test_unstable_alpha_interval_not_certified():
    """Above alpha* (Case 2 frequency) the interval is not proven; below it is."""
    p = get_preset("paper")
    cfg, loop = p.controller, loop_from_preset(p)
    th0 = excitation_theta(p.case2.period, p.dt)
    bad = sweep.prove_box(cfg, loop, 0.34, 0.345, th0, th0)
    assert bad.status != "proven"
    good = sweep.prove_box(cfg, loop, 0.1, 0.101, th0, th0)
    assert good.status == "proven"
    rho = [float(np.max(np.abs(np.linalg.eigvals(response_at(follower_lti(cfg, a, loop), [th0])[0]))))
           for a in (0.1, 0.1005, 0.101)]
    assert max(rho) < 1.0 and good.max_rho_mid < 1.0


def test_band_certificate_agrees_with_dense_grid():
    """A proven alpha x theta box has dense-grid rho < 1 at every alpha sampled in it."""
    p = get_preset("paper")
    cfg, loop = p.controller, loop_from_preset(p)
    res = sweep.prove_box(cfg, loop, 0.0, 0.002, 0.5, np.pi, max_evaluations=400)
    assert res.status == "proven"
    grid = np.linspace(0.5, np.pi, 200)
    for a in (0.0, 0.001, 0.002):
        sup, _ = band_sup(follower_lti(cfg, a, loop), grid)
        assert sup < 1.0
    # the same band at alpha = 0 including the low frequencies where rho > 1: never proven
    low = sweep.prove_box(cfg, loop, 0.0, 0.0, 0.003, 0.006, max_evaluations=200)
    assert low.status != "proven"
    sup, _ = band_sup(follower_lti(cfg, 0.0, loop), np.linspace(0.003, 0.006, 50))
    assert sup > 1.0


def test_reported_range_is_what_was_proven():
    """alpha_range is the union of proven boxes from 0 without a gap, and the failure lies above it."""
    p = get_preset("paper")
    cfg, loop = p.controller, loop_from_preset(p)
    th0 = excitation_theta(p.case2.period, p.dt)
    r = sweep.prove_alpha_range(cfg, loop, 0.02, th0, th0, width=0.01)
    assert r.alpha_range is not None and r.alpha_range[0] == 0.0
    proven = sorted((b["alpha_lo"], b["alpha_hi"]) for b in r.boxes if b["status"] == "proven")
    top = 0.0
    for lo, hi in proven:
        assert lo <= top + 1e-15
        top = max(top, hi)
        if top >= r.alpha_range[1]:
            break
    assert top == pytest.approx(r.alpha_range[1]) and r.alpha_range[1] == pytest.approx(0.02)
    d = sweep.alpha_star_band_proof(cfg, loop, None, 0.01)
    assert d["alpha_range"] is None and d["continuous_in_alpha"] is False and d["value"] is None


def test_gap_ref_does_not_enter_the_matrices():
    """The robust box's gap_ref +-20 % cannot change A, B, C, D (affine part only)."""
    from dataclasses import replace
    p = get_preset("paper")
    cfg, loop = p.controller, loop_from_preset(p)
    cfg2 = replace(cfg, human=replace(cfg.human, gap_ref=cfg.human.gap_ref * 1.2))
    a, b = follower_lti(cfg, 0.3, loop), follower_lti(cfg2, 0.3, loop)
    for X, Y in zip((a.A, a.B, a.C, a.D), (b.A, b.B, b.C, b.D)):
        assert np.array_equal(X, Y)


def test_true_driver_equal_to_belief_reproduces_the_belief_model():
    """Scales 1 give the belief's model; other scales change only the driver's delay-line row."""
    p = get_preset("paper")
    cfg, loop = p.controller, loop_from_preset(p)
    f = follower_lti(cfg, 0.4, loop)
    d1 = robust.driver_lti(cfg, 0.4, loop, 1.0, 1.0)
    assert np.max(np.abs(d1.A - f.A)) < 1e-12
    d2 = robust.driver_lti(cfg, 0.4, loop, 2.0, 0.5)
    diff = np.flatnonzero(np.max(np.abs(d2.A - f.A), axis=1) > 1e-12)
    assert list(diff) == [3]            # h_1 = the true driver's command


@pytest.mark.slow
def test_chunks_for_a_distributed_map_give_the_same_claim():
    """Independent pieces of the alpha range (a mapper can distribute them) join to the same claim."""
    p = get_preset("paper")
    cfg, loop = p.controller, loop_from_preset(p)
    th0 = excitation_theta(p.case2.period, p.dt)
    one = sweep.prove_alpha_range(cfg, loop, 0.02, th0, th0, width=0.01)
    two = sweep.prove_alpha_range(cfg, loop, 0.02, th0, th0, width=0.01, chunks=2,
                                  mapper=lambda f, xs: [f(x) for x in xs])
    assert one.alpha_range == two.alpha_range == (0.0, 0.02)


def test_claim_stops_at_the_first_piece_not_proven():
    """The join of independent pieces: a proven piece above a failed one does not extend the claim."""
    p = get_preset("paper")
    cfg, loop = p.controller, loop_from_preset(p)

    def fake(f, xs):              # pieces [0, .1], [.1, .2], [.2, .3]: the middle one fails at 0.15
        return [sweep.PieceResult(top=0.1, boxes=[], failure=None),
                sweep.PieceResult(top=0.15, boxes=[],
                                  failure={"alpha_lo": 0.15, "alpha_hi": 0.16, "status": "undecided"}),
                sweep.PieceResult(top=0.3, boxes=[], failure=None)]
    r = sweep.prove_alpha_range(cfg, loop, 0.3, 0.1, 0.1, chunks=3, mapper=fake)
    assert r.alpha_range == (0.0, 0.15) and r.failure["alpha_lo"] == 0.15

    def first_fails(f, xs):
        return [sweep.PieceResult(top=None, boxes=[],
                                  failure={"alpha_lo": 0.0, "alpha_hi": 0.01, "status": "witness"}),
                sweep.PieceResult(top=0.2, boxes=[], failure=None)]
    assert sweep.prove_alpha_range(cfg, loop, 0.2, 0.1, 0.1, chunks=2, mapper=first_fails).alpha_range is None


def test_robust_alpha_star_of_the_belief_alone_is_the_float_alpha_star():
    """A driver box holding only the belief gives the float alpha* at the Case 2 frequency."""
    from hm_controller.verification.bounds import alpha_star
    p = get_preset("paper")
    cfg, loop = p.controller, loop_from_preset(p)
    th0 = excitation_theta(p.case2.period, p.dt)
    box = {"reaction_delay_s": (0.8, 0.8), "q_v_scale": (1.0,), "q_g_scale": (1.0,), "gap_ref_scale": (0.8, 1.2)}
    rb = robust.alpha_star_robust(cfg, loop, th0, box, tol=2e-3)
    ref = alpha_star(cfg, loop, "theta0", th0).value
    assert rb["drivers"] == 1 and rb["sampled"] is True
    assert abs(rb["theta0"]["value"] - ref) <= 2e-3
    w = rb["theta0"]["witness"]
    assert w["rho"] > 1.0 and w["alpha_h"] > ref
    assert rb["value"] is None and rb["witness"]["alpha_h"] == 0.0      # paper: no alpha is band stable


def _rho_grid(sys, thetas):
    return np.array([float(np.max(np.abs(np.linalg.eigvals(G)))) for G in response_at(sys, thetas)])


def test_first_order_bound_refuses_an_interval_that_crosses_rho_one():
    """A theta interval whose centre has rho < 1 but which holds rho > 1 (paper, alpha_h = 0) is not proven."""
    p = get_preset("paper")
    cfg, loop = p.controller, loop_from_preset(p)
    f = follower_lti(cfg, 0.0, loop)
    c, h = 0.0095, 0.001
    rho = _rho_grid(f, np.linspace(c - h, c + h, 41))
    assert rho[20] < 1.0 < rho.max()                  # the centre is fine, the interval is not
    b = balls.ball_lti(cfg, 0.0, loop)
    assert balls.first_order_bound(b, c, h)[0] != "proven"
    assert b.bound(c, h)[0] != "proven"


def test_first_order_bound_proves_wide_theta_intervals_that_hold():
    """Where rho < 1 on a dense grid, the first-order form proves theta intervals the resolvent form
    cannot, at one alpha_h and over an alpha box."""
    p = get_preset("headway")
    cfg, loop = p.controller, loop_from_preset(p)
    c, h = 2.0, 0.04
    grid = np.linspace(c - h, c + h, 21)
    for box in ((0.0, 0.0), (0.3, 0.3001)):
        b = balls.ball_lti(cfg, box, loop)
        assert balls.first_order_bound(b, c, h)[0] == "proven"
        assert balls.entrywise_bound(b, c, h)[0] != "proven"          # the resolvent form needs narrower ones
        for a in box:
            assert _rho_grid(follower_lti(cfg, a, loop), grid).max() < 1.0


def test_pieces_tighten_the_derivative_and_keep_the_enclosure():
    """Joining the derivative over sub-intervals keeps the float matrices inside and is tighter."""
    p = get_preset("headway")
    cfg, loop = p.controller, loop_from_preset(p)
    box = (0.3, 0.302)
    one, four = balls.ball_lti(cfg, box, loop), balls.ball_lti(cfg, box, loop, pieces=4)
    for a in (box[0], 0.3013, box[1]):
        f = follower_lti(cfg, a, loop)
        for M, X in zip((four.A, four.B, four.C, four.D), (f.A, f.B, f.C, f.D)):
            assert _contains(M, X)
    # the float derivative (central difference) lies in the joined enclosure, which is narrower
    d = 1e-6
    fd = (follower_lti(cfg, 0.301 + d, loop).A - follower_lti(cfg, 0.301 - d, loop).A) / (2 * d)
    rows = four.deriv[0].tolist()
    assert all(rows[i][j].overlaps(type(rows[i][j])(float(fd[i, j]), 1e-4)) for i in range(fd.shape[0])
               for j in range(fd.shape[1]))
    assert norm_upper(four.deriv[0]) < norm_upper(one.deriv[0])


def test_proven_theta_partition_covers_the_band_and_can_be_reused():
    """The proven leaves tile [theta_lo, theta_hi] without a gap; restarting from them proves each at once."""
    p = get_preset("paper")
    cfg, loop = p.controller, loop_from_preset(p)
    b = balls.ball_lti(cfg, (0.0, 0.002), loop)
    leaves: list = []
    st, _, _, n1 = sweep.certify_frequency(b, 0.5, np.pi, max_evaluations=400, leaves=leaves)
    assert st == "proven"
    leaves.sort()
    assert leaves[0][0] == 0.5 and leaves[-1][1] == np.pi
    assert all(x[1] == y[0] for x, y in zip(leaves[:-1], leaves[1:]))
    again: list = []
    st2, _, _, n2 = sweep.certify_frequency(b, 0.5, np.pi, edges=[lo for lo, _ in leaves][1:], leaves=again)
    assert st2 == "proven" and n2 == len(leaves) <= n1 and sorted(again) == leaves
