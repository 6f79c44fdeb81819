"""Platoon simulation of the shared controller and the paper's evaluation (Section III).

Modules: :mod:`.vehicles` (longitudinal dynamics), :mod:`.drivers` (MPC human, IDM, recorded),
:mod:`.leader` (speed profiles), :mod:`.platoon` (the per-step loop of docs/simulation_loop.md),
:mod:`.scenarios` (Cases 1-3), :mod:`.measures` (measures of effectiveness),
:mod:`.reproduce` (the five evaluations), :mod:`.report`, :mod:`.plots` and :mod:`.cli`.
"""

from .platoon import Collision, PlatoonSpec, SimResult, simulate_follower, simulate_platoon

__all__ = ["Collision", "PlatoonSpec", "SimResult", "simulate_follower", "simulate_platoon"]
