"""Engines of the platoon loop (docs/simulation_loop.md): who computes the agents of a step.

:mod:`.python` (the reference, in Python and the C core), :mod:`.fmu` (the FMUs through an fmpy
master) and :mod:`.sumo` (SUMO moves the vehicles). :data:`ENGINES` names them; an engine class
carries its own command-line options (:attr:`hm_controller.sim.loop.Engine.OPTIONS`), so that
:func:`engine_setup` turns parsed arguments into the chosen engine's keyword options and refuses
the options of every other engine. A new engine implements the contract of
:class:`hm_controller.sim.loop.Engine` and is added here.
"""

from __future__ import annotations

from importlib import import_module

from ...validation import ParameterError
from ..loop import Engine, EngineSetup

__all__ = ["ENGINES", "ENGINE_NAMES", "engine_class", "make_engine", "add_engine_arguments", "engine_setup"]

#: Engines of the loop: name -> ``"module:class"`` in this package (imported on use, so that a
#: run on the Python engine imports neither fmpy nor SUMO).
ENGINES = {"python": ".python:PythonEngine", "fmu": ".fmu:FmuEngine", "sumo": ".sumo:SumoEngine"}
#: Their names, the choices of ``--engine``.
ENGINE_NAMES = tuple(ENGINES)


def engine_class(name: str) -> type:
    """The :class:`~hm_controller.sim.loop.Engine` subclass named ``name``."""
    if name not in ENGINES:
        raise ParameterError(f"engine must be one of {', '.join(ENGINES)}, got {name!r}")
    module, cls = ENGINES[name].split(":")
    return getattr(import_module(module, __name__), cls)


def make_engine(name: str, spec, leader, n_steps: int, **options) -> Engine:
    """The engine ``name`` for ``spec`` and the leader profile ``leader`` (not yet started)."""
    return engine_class(name)(spec, leader, n_steps, **options)


def add_engine_arguments(parser) -> None:
    """Add ``--engine`` and every engine's own options to a parser (``hmcacc simulate``)."""
    parser.add_argument("--engine", default="python", choices=ENGINE_NAMES,
                        help="engine of the platoon loop: python (default), fmu (the FMUs, fmpy master) or "
                             "sumo (SUMO moves the vehicles; needs the [sumo] extra)")
    for name in ENGINE_NAMES:
        for opt in engine_class(name).OPTIONS:
            opt.add_to(parser)


def engine_setup(args, dt: float) -> EngineSetup:
    """The chosen ``args.engine``'s keyword options from parsed arguments.

    Options of another engine are refused (they would be ignored silently), naming them.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by a parser that :func:`add_engine_arguments` set up.
    dt : float
        Control interval [s] of the run.
    """
    chosen = engine_class(args.engine)
    for name in ENGINE_NAMES:
        if name == args.engine:
            continue
        given = engine_class(name).given_options(args)
        if given:
            flags = ", ".join(o.flag for o in given)
            raise ParameterError(f"{flags} apply to --engine {name} only, got --engine {args.engine}")
    return chosen.setup(chosen.given_options(args), dt)
