"""Benchmark of the online driver identification (:class:`hm_controller.identify.identifier.DriverIdentifier`).

One identifier with the default bank (delays 0 .. 20 steps) learns a true driver (``q_v`` x 0.3,
delay 8 steps, command noise 0.05 m/s^2) from synthetic data at ``K = 30``: random states and
machine plans, and the driver's Theorem 1 command to the plan of ``k - 8``. Per sample, the time
of :meth:`DriverIdentifier.observe` is taken; printed are the median of the samples without a
relinearisation (the per-step cost; target <= 50 us), the mean over all samples (the
relinearisations amortised), the cost of one relinearisation of the bank, and, side by side, the
median of one :meth:`hm_controller.core.controller.SharedController.step` (Python backend, constant
authority) with the ratio. Medians, since other processes on a shared machine only add time.
Run ``python -m hm_controller.benchmarks.bench_identify [--steps N] [--horizon K]``.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

__all__ = ["run", "main"]


def run(steps: int = 2000, horizon: int = 30, seed: int = 0) -> dict:
    """Time ``steps`` samples of the identifier (module docstring); figures in microseconds."""
    from hm_controller.core.controller import ControllerConfig, SharedController
    from hm_controller.identify.identifier import DriverIdentifier, first_command_coefficients
    from hm_controller.core.params import Weights
    from hm_controller.perf import blas_single_thread
    from hm_controller.core.schedules import ConstantAuthority

    rng = np.random.default_rng(seed)
    n, dt, delay = horizon - 1, 0.1, 8
    alphas = np.full(n, 0.3)
    belief = Weights(1.0, 0.1, 1.0, 14.0, name="human")
    c_true = first_command_coefficients(dt, alphas, [0.3], [0.1], [14.0])[0]
    X = np.column_stack([rng.normal(0, 0.5, steps), 14.0 + rng.normal(0, 2, steps)])
    U = np.cumsum(rng.normal(0, 0.05, (steps, n)), axis=1)
    Z = np.column_stack([X, U, np.ones(steps)])
    y = np.array([Z[max(k - delay, 0)] @ c_true for k in range(steps)]) + rng.normal(0, 0.05, steps)
    with blas_single_thread():
        idf = DriverIdentifier(dt, horizon, belief)
        plain, relin = [], []
        for k in range(steps):
            before = idf.linearizations
            t0 = time.perf_counter()
            idf.observe(X[k], U[k], alphas, float(y[k]))
            el = time.perf_counter() - t0
            (relin if idf.linearizations != before else plain).append(el)
        ctrl = SharedController(ControllerConfig(horizon=horizon, human=belief), ConstantAuthority(0.3),
                                backend="python")
        ctl = []
        for k in range(min(steps, 500)):
            t0 = time.perf_counter()
            ctrl.step(k * dt, 10.0, 10.0 + X[k, 0], X[k, 1], None, U[k])
            ctl.append(time.perf_counter() - t0)
    est = idf.estimate
    us = 1e6
    total = np.concatenate([plain, relin])
    return {"horizon": horizon, "candidates": idf.size, "steps": steps,
            "observe_median_us": float(np.median(plain) * us),
            "observe_mean_us": float(np.mean(total) * us),
            "relinearizations": len(relin),
            "relinearize_median_us": float(np.median(relin) * us) if relin else float("nan"),
            # the median step plus the relinearisations spread over the samples (robust to load)
            "amortized_us": float((np.median(plain) * len(total) + np.median(relin) * len(relin)) / len(total) * us)
            if relin else float(np.median(plain) * us),
            "controller_step_median_us": float(np.median(ctl) * us),
            "estimate": est.as_dict()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000, help="samples (default 2000)")
    ap.add_argument("--horizon", type=int, default=30, help="K (default 30)")
    args = ap.parse_args(argv)
    r = run(args.steps, args.horizon)
    sys.stdout.write(
        f"DriverIdentifier.observe, K={r['horizon']}, {r['candidates']} candidate delays, {r['steps']} samples:\n"
        f"  per step (median, no relinearisation) {r['observe_median_us']:.1f} us (target <= 50 us)\n"
        f"  amortised (median + relinearisations)  {r['amortized_us']:.1f} us "
        f"({r['relinearizations']} relinearisations of {r['relinearize_median_us']:.0f} us each); "
        f"mean {r['observe_mean_us']:.1f} us\n"
        f"  SharedController.step (Python, same alpha) {r['controller_step_median_us']:.1f} us: "
        f"ratio identifier / controller = {r['observe_median_us'] / r['controller_step_median_us']:.2f}\n"
        f"  estimate {r['estimate']} (true: ratio_v 0.3, ratio_g 0.1, gap_ref 14, delay 8)\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
