"""Verification suite of hmcacc: string stability (docs/conventions.md, section 7), cross-checks.

* :mod:`verification.lti` - the closed-loop follower of docs/simulation_loop.md as an LTI system;
* :mod:`verification.frequency` - its frequency responses and string-stability measures;
* :mod:`verification.bounds` - the critical authority ``alpha*`` by bisection, with certificates;
* :mod:`verification.crosscheck` - cvxpy cross-checks of Theorems 1 and 2 and the constrained QP;
* :mod:`verification.odd` - ``alpha*`` over the loop parameters (the ODD map);
* :mod:`verification.report` and :mod:`verification.cli` - ``hmcacc verify``.
"""
