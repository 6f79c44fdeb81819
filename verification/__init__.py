"""Verification suite of hmcacc: string stability (docs/conventions.md, section 7), its proofs and
cross-checks; docs/proofs.md gives the mathematics and the index from each claim to its code.

* :mod:`verification.lti` - the closed-loop follower of docs/simulation_loop.md as an LTI system;
* :mod:`verification.frequency` - its frequency responses and string-stability measures;
* :mod:`verification.bounds` - the critical authority ``alpha*`` by bisection, with certificates
  (Stein inertia at a frequency, branch and bound on frequency intervals), and the H-inf norm;
* :mod:`verification.proofs` - proofs for every ``alpha_h`` of an interval, in rigorous arithmetic:

  * :mod:`verification.proofs.intervals` - python-flint balls and norm bounds;
  * :mod:`verification.proofs.chain` - Theorem 1, the condensed Theorem 2 law and the closed loop;
  * :mod:`verification.proofs.certificates` - Stein and Lyapunov certificates, the arc cover;
  * :mod:`verification.proofs.enclosure` - the contract of an enclosure over an ``alpha`` box;
  * :mod:`verification.proofs.taylor` - Taylor models in ``alpha_h`` (the default method);
  * :mod:`verification.proofs.balls` - balls with a mean-value form (the comparison method);
  * :mod:`verification.proofs.sweep` - the boxes, the sweep over ``[0, a]``, ``alpha_star_band_proof``;

* :mod:`verification.robust` - the sampled robust ``alpha*`` over a box of true drivers;
* :mod:`verification.agreement` - the LTI model and ``rho`` against the platoon simulator;
* :mod:`verification.crosscheck` - cvxpy cross-checks of Theorems 1 and 2 and the constrained QP;
* :mod:`verification.odd` - ``alpha*`` over the loop parameters (the ODD map, a sweep kind);
* :mod:`verification.checks` - the steps of ``hmcacc verify``, one function per check or finding;
* :mod:`verification.claims` - the index claim -> function -> test (``VERIFY.md``, docs/proofs.md);
* :mod:`verification.report`, :mod:`verification.plots` and :mod:`verification.cli` -
  ``hmcacc verify``: ``run_verify``, ``verify.json`` / ``VERIFY.md``, the figures, the subcommand;
* :mod:`verification.bench` - timing of ``alpha*`` and of ``hmcacc verify --quick`` against targets.
"""
