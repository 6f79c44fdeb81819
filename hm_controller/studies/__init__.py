"""Studies built on the platoon loop: the paper's evaluation and what extends it.

Presets (:mod:`.presets`), the cases (:mod:`.scenarios`), one ``simulate`` run (:mod:`.simulate`),
the five evaluations (:mod:`.reproduce`) with their report and figures (:mod:`.report`,
:mod:`.plots`), robustness (:mod:`.robustness`), sensitivity (:mod:`.sensitivity`), the vehicle
mismatch (:mod:`.mismatch`), drivers the machine did not model (:mod:`.driver_evaluation`),
SUMO's takeover baseline (:mod:`.sumo_toc`) and sweeps (:mod:`.sweep`, :mod:`.sweep_spec`,
:mod:`.sweep_plots`).
"""
