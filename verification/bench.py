"""Speed of the verification against its targets, printed as ratios.

``python -m hm_controller.verification.bench [--verify]`` times, on the ``paper`` preset, the analytic
``alpha*`` at the Case 2 frequency and over the band (bisection included; target 5 s each) and, with
``--verify``, the ``--quick`` verification (target 120 s). A ratio below 1 meets the target.
The first run of each (cold: every condensed QP is built) and the median of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

__all__ = ["main", "TARGETS"]

#: Targets [s].
TARGETS = {"alpha_star_theta0": 5.0, "alpha_star_band": 5.0, "verify_quick": 120.0}


def _times(fn, repeat: int) -> tuple:
    """(first run, median of all runs) [s]; in a fresh process the first run builds every condensed QP."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return times[0], statistics.median(times)


def main(argv=None) -> int:
    """Run the timings and print ``name: time [s] / target [s] = ratio``; exit 0."""
    ap = argparse.ArgumentParser(prog="python -m hm_controller.verification.bench",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="repetitions (median), default 3")
    ap.add_argument("--verify", action="store_true", help="also time run_verify(quick=True)")
    args = ap.parse_args(argv)
    from hm_controller.studies.presets import get_preset

    from .agreement import loop_from_preset
    from .bounds import alpha_star
    from .frequency import excitation_theta
    from .report import run_verify
    preset = get_preset("paper")
    cfg, loop = preset.controller, loop_from_preset(preset)
    th0 = excitation_theta(preset.case2.period, preset.dt)

    def run(criterion):
        return lambda: alpha_star(cfg, loop, criterion, th0 if criterion == "theta0" else None)

    rows = {"alpha_star_theta0": _times(run("theta0"), args.repeat),
            "alpha_star_band": _times(run("band"), args.repeat)}
    if args.verify:
        rows["verify_quick"] = _times(lambda: run_verify(preset, quick=True), 1)
    for name, (first, med) in rows.items():
        tgt = TARGETS[name]
        sys.stdout.write(f"{name}: first (cold) {first:.3f} s / {tgt:.0f} s = {first / tgt:.3f}; "
                         f"median {med:.3f} s / {tgt:.0f} s = {med / tgt:.3f}\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
