"""The shared controller itself: the pair model, Theorem 1, Theorem 2 with its constraints, fusion.

* :mod:`.dynamics` - the vehicle-pair model, Eqs. (1)-(12), and the fusion of Eq. (6);
* :mod:`.params` - weights, constraints and the controller's configuration;
* :mod:`.human` - the human reaction function, Theorem 1;
* :mod:`.gmpc` - the machine's game-based MPC, Theorem 2, condensed;
* :mod:`.qp` - the constraints (36)-(37), enforced;
* :mod:`.schedules` - authority schedules;
* :mod:`.controller` - :class:`~.controller.SharedController`, the step API, and its backends;
* :mod:`.equilibrium` - equilibrium gaps for a constant authority;
* :mod:`.reference` - the paper's printed forms, for cross-checks;
* :mod:`.solve_io` - one problem as JSON (``hmcacc solve``).

Nothing here knows about the C core, the simulator or the FMUs: the C backend registers itself
(:func:`.controller.register_backend`) from :mod:`hm_controller.ccore`.
"""
