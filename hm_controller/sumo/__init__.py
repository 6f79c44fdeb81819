"""SUMO as an engine of the platoon loop and SUMO's own takeover model as a baseline (docs/sumo.md).

Optional: needs the ``[sumo]`` extra (``eclipse-sumo``, ``libsumo``, ``traci``, ``sumolib``);
without it every entry point raises a :class:`~hm_controller.validation.ParameterError` saying so.
"""
