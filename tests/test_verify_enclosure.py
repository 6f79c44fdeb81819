"""The enclosure contract (verification/proofs/enclosure.py): what the base class refuses, and both
implementations (Taylor models, balls) meeting it on the same alpha box."""

import math

import numpy as np
import pytest

pytest.importorskip("flint")

from flint import acb, arb  # noqa: E402

from hm_controller.studies.presets import get_preset  # noqa: E402
from hm_controller.validation import ParameterError  # noqa: E402
from hm_controller.verification.agreement import loop_from_preset  # noqa: E402
from hm_controller.verification.frequency import excitation_theta, response_at  # noqa: E402
from hm_controller.verification.lti import follower_lti  # noqa: E402
from hm_controller.verification.proofs import balls, sweep, taylor  # noqa: E402
from hm_controller.verification.proofs.enclosure import (STATUSES, WITNESS_MARGIN, ContractError,  # noqa: E402
                                                         Enclosure)
from hm_controller.verification.proofs.intervals import acb_mat  # noqa: E402


class _Scripted(Enclosure):
    """An enclosure that returns what it is told (to test what the base class checks)."""

    half_width = 0.0
    speed_index = None

    def __init__(self, status="open", rho=0.5, stable=True):
        self.status, self.rho, self.answer = status, rho, stable

    def _bound_impl(self, theta, h):
        return self.status, self.rho

    def _stable_impl(self, max_intervals):
        return self.answer


def test_a_subclass_without_both_impl_methods_is_refused():
    class NoStable(Enclosure):
        def _bound_impl(self, theta, h):
            return "open", 0.5

    class NoBound(Enclosure):
        def _stable_impl(self, max_intervals):
            return True

    for cls, missing in ((NoStable, "_stable_impl"), (NoBound, "_bound_impl")):
        with pytest.raises(TypeError, match=missing):
            cls()
    with pytest.raises(TypeError):
        Enclosure()


@pytest.mark.parametrize("status,rho", [("proven", 0.9), ("open", 0.99), ("open", math.nan),
                                        ("witness", 1.0 + 10 * WITNESS_MARGIN)])
def test_results_that_keep_the_contract_pass_through(status, rho):
    e = _Scripted(status, rho)
    st, r = e.bound(0.3, 0.01)
    assert st == status and (r == rho or (math.isnan(r) and math.isnan(rho)))
    assert e.point(0.3) == status


@pytest.mark.parametrize("status,rho,what", [
    ("certain", 0.5, "status 'certain'"),                        # not a status of the contract
    ("witness", 0.99, "witness"),                                 # a witness needs rho_mid > 1
    ("witness", math.nan, "witness"),
    ("proven", 1.0 + 10 * WITNESS_MARGIN, "proved"),              # a proof where the sample violates
    ("proven", math.nan, "proved"),
    ("open", 1.5, "witness"),                                     # rho_mid > 1 is a witness, not open
])
def test_results_that_break_the_contract_are_refused(status, rho, what):
    with pytest.raises(ContractError, match=what):
        _Scripted(status, rho).bound(0.3, 0.0)


def test_bad_arguments_and_a_non_bool_stability_are_refused():
    e = _Scripted()
    for theta, h in ((math.nan, 0.0), (0.3, -1e-3), (0.3, math.inf)):
        with pytest.raises(ParameterError):
            e.bound(theta, h)
    with pytest.raises(ParameterError, match="max_intervals"):
        e.stable(0)
    assert e.stable() is True and _Scripted(stable=np.bool_(False)).stable() is False
    with pytest.raises(ContractError, match="bool"):
        _Scripted(stable="yes").stable()


@pytest.fixture(scope="module", params=[("paper", (0.1, 0.101)), ("headway", (0.3, 0.302))])
def both(request):
    """The same alpha box as a Taylor-model and as a ball enclosure."""
    name, box = request.param
    p = get_preset(name)
    cfg, loop = p.controller, loop_from_preset(p)
    return (p, cfg, loop, box, taylor.TaylorLTI(cfg, loop, *box, degree=sweep.TM_DEGREE),
            balls.ball_lti(cfg, box, loop))


def test_both_enclosures_keep_the_contract_on_the_same_box(both):
    """Both are Enclosures of the same box; every bound has a status of the contract, the same
    centre sample rho (which is the float rho of the follower at the box centre), and they never
    contradict each other (one proving where the other has a witness)."""
    p, cfg, loop, box, tm, bl = both
    assert isinstance(tm, Enclosure) and isinstance(bl, Enclosure)
    assert tm.half_width == bl.half_width == pytest.approx(0.5 * (box[1] - box[0]))
    assert tm.speed_index == bl.speed_index
    centre = follower_lti(cfg, 0.5 * (box[0] + box[1]), loop)
    th0 = excitation_theta(p.case2.period, p.dt)
    for theta, h in ((th0, 0.0), (0.5, 0.0), (0.5, 0.01), (2.0, 0.04)):
        (st_t, r_t), (st_b, r_b) = tm.bound(theta, h), bl.bound(theta, h)
        assert st_t in STATUSES and st_b in STATUSES
        rho = float(np.max(np.abs(np.linalg.eigvals(response_at(centre, [theta])[0]))))
        assert r_t == pytest.approx(rho, rel=1e-9) and r_b == pytest.approx(rho, rel=1e-9)
        assert {st_t, st_b} != {"proven", "witness"}
        assert tm.point(theta) == tm.bound(theta, 0.0)[0] and bl.point(theta) == bl.bound(theta, 0.0)[0]
    # a frequency where rho is well below 1 on the box: both prove it, and internal stability
    assert tm.point(0.5) == bl.point(0.5) == "proven"
    assert tm.stable() is True and bl.stable() is True


def _tm_value(C, r, t):
    """The Taylor model's value at ``t`` as balls: the polynomial of the float coefficients ``C``
    (evaluated in arb) plus the allowance ``r``."""
    return [[sum((arb(float(C[k][i, j])) * t ** k for k in range(len(C))), arb(0)) + arb(0, float(r[i, j]))
             for j in range(C.shape[2])] for i in range(C.shape[1])]


def test_ball_enclosure_contains_the_taylor_model_values(both):
    """At alpha_h of the box (ends and centre), the Taylor model's A, B, C, D and its response at a
    frequency, with their allowances, lie inside the ball enclosure of the whole box (two
    independent enclosures of the same matrices: the ball one is the wider)."""
    p, cfg, loop, box, tm, bl = both
    c = 0.5 * (box[0] + box[1])
    responses = {th: (acb_mat(bl.C) * balls.resolvent(bl.A, th) * acb_mat(bl.B) + acb_mat(bl.D)).tolist()
                 for th in (0.05, 0.5, 2.0)}
    for a in (box[0], c, box[1]):
        t = arb(a) - arb(c)
        for M, C, r in ((bl.A, tm.A, tm.rA), (bl.B, tm.B, tm.rB), (bl.C, tm.C, tm.rC), (bl.D, tm.D, tm.rD)):
            T, rows = _tm_value(C, r, t), M.tolist()
            assert all(rows[i][j].contains(T[i][j]) for i in range(len(T)) for j in range(len(T[0])))
        for th, G in responses.items():
            X = tm.response(th)[0]
            # spectral-norm tail bounds every entry; 1e-12 allows for the float exp(j theta) of the
            # model (within 1e-15 of the exact point) and the float coefficients' products
            rad = arb(0, X.T + 1e-12)
            for i in range(X.P.shape[1]):
                for j in range(X.P.shape[2]):
                    v = sum((acb(float(X.P[k, i, j].real), float(X.P[k, i, j].imag)) * t ** k
                             for k in range(len(X.P))), acb(0))
                    assert G[i][j].contains(acb(v.real + rad, v.imag + rad))


def test_the_frequency_cover_needs_only_the_contract():
    """certify_frequency works with any Enclosure: all proven tiles the band, a witness stops it."""
    leaves: list = []
    st, wt, rho, n = sweep.certify_frequency(_Scripted("proven", 0.5), 0.1, 1.0, leaves=leaves)
    assert (st, wt, rho) == ("proven", None, 0.5) and n == len(leaves)
    leaves.sort()
    assert leaves[0][0] == 0.1 and leaves[-1][1] == 1.0
    assert all(x[1] == y[0] for x, y in zip(leaves[:-1], leaves[1:]))
    st, wt, rho, n = sweep.certify_frequency(_Scripted("witness", 1.2), 0.1, 1.0)
    assert st == "witness" and 0.1 <= wt <= 1.0 and rho == 1.2 and n == 1
