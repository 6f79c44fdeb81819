"""Platoon simulation of the shared controller and the paper's evaluation (Section III).

Modules: :mod:`.loop` (the one platoon loop of docs/simulation_loop.md and the engine contract),
:mod:`.spec` (the platoon), :mod:`.platoon` (the Python engine), :mod:`.vehicles` (longitudinal
dynamics), :mod:`.drivers` (MPC human, IDM, recorded), :mod:`.leader` (speed profiles),
:mod:`.presets` (parameter sets), :mod:`.scenarios` (Cases 1-3), :mod:`.measures` (measures of
effectiveness), :mod:`.reproduce` (the five evaluations), :mod:`.report`, :mod:`.plots` and
:mod:`.cli`. The FMU engine is :class:`hm_controller.sim.engines.fmu.FmuEngine`.
"""

from .loop import Collision, Engine, SimResult, make_engine, run_platoon
from .engines.python import PythonEngine, simulate_follower, simulate_platoon
from .spec import PlatoonSpec

__all__ = ["Collision", "Engine", "PlatoonSpec", "PythonEngine", "SimResult", "make_engine", "run_platoon",
           "simulate_follower", "simulate_platoon"]
