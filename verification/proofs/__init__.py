"""Proofs of string stability for every ``alpha_h`` of an interval (docs/proofs.md).

The closed-loop follower is computed in rigorous arithmetic, independently of the floating-point
controller, over boxes of ``alpha_h``; certificates checked in that arithmetic prove
``rho(G(exp(j theta))) < 1`` and internal stability on each box, and a sweep covers ``[0, a]``.

* :mod:`verification.proofs.intervals` - python-flint balls: availability, balls of intervals,
  midpoints, exact conversions, upper bounds of spectral norms;
* :mod:`verification.proofs.chain` - the chain in generic arithmetic: Theorem 1 (Eqs. (19)-(26)),
  the condensed Theorem 2 law, the closed loop of docs/simulation_loop.md;
* :mod:`verification.proofs.certificates` - positive definiteness, Lyapunov and Stein
  certificates in balls, the arc cover proving that no eigenvalue crosses the unit circle;
* :mod:`verification.proofs.enclosure` - the contract of an enclosure of the follower over an
  ``alpha`` box (:class:`~verification.proofs.enclosure.Enclosure`, an abstract base class);
* :mod:`verification.proofs.taylor` - Taylor models in ``alpha_h`` and their enclosure
  (:class:`~verification.proofs.taylor.TaylorLTI`, the default method);
* :mod:`verification.proofs.balls` - balls with a mean-value form in ``alpha_h``
  (:class:`~verification.proofs.balls.BallLTI`, kept as the comparison method);
* :mod:`verification.proofs.sweep` - one ``alpha`` x ``theta`` box, the sweep over ``[0, a]`` and
  ``alpha_star_band_proof`` of ``verify.json``.

The modules import one way: ``chain`` and ``certificates`` use ``intervals``; ``taylor`` and
``balls`` use those and ``enclosure``; ``sweep`` uses ``taylor`` and ``balls``.
"""
