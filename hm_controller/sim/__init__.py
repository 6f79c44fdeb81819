"""Platoon simulation of the shared controller (Section III of the paper).

Modules: :mod:`.loop` (the one platoon loop of docs/simulation_loop.md and the engine contract),
:mod:`.spec` (the platoon), :mod:`.vehicles` (longitudinal dynamics), :mod:`.drivers` (MPC human,
IDM, recorded), :mod:`.leader` (speed profiles), :mod:`.measures` (measures of effectiveness) and
:mod:`.output` (the trajectory CSV and JSON texts). The engines are in :mod:`.engines` (the Python
engine :class:`~hm_controller.sim.engines.python.PythonEngine`, the FMU engine
:class:`~hm_controller.sim.engines.fmu.FmuEngine`, the SUMO engine); the presets, the paper's
cases and evaluations are in :mod:`hm_controller.studies`.
"""

from .loop import Collision, Engine, SimResult, make_engine, run_platoon
from .engines.python import PythonEngine, simulate_follower, simulate_platoon
from .spec import PlatoonSpec

__all__ = ["Collision", "Engine", "PlatoonSpec", "PythonEngine", "SimResult", "make_engine", "run_platoon",
           "simulate_follower", "simulate_platoon"]
