"""Engines of the platoon loop (docs/simulation_loop.md): who computes the agents of a step.

:mod:`.python` (the reference, in Python and the C core), :mod:`.fmu` (the FMUs through an fmpy
master) and :mod:`.sumo` (SUMO moves the vehicles).
"""
