"""Process-level performance settings for the controller's small dense linear algebra.

The controller factorises and solves matrices of size ``~2K`` (``K`` the horizon). OpenBLAS runs
such small triangular solves multi-threaded, and when the cores are shared with other processes
(a co-simulation, a test run, a CI machine) its threads wait for each other: a 60x60 triangular
solve that takes 45 us on one thread was measured at 8-10 ms with two threads on a loaded 2-core
machine. The ``hmcacc`` commands therefore run BLAS single-threaded; library users embedding the
controller can do the same with :func:`blas_single_thread` (or ``OPENBLAS_NUM_THREADS=1``).
"""

from __future__ import annotations

import contextlib
import logging

__all__ = ["blas_single_thread"]

log = logging.getLogger(__name__)


@contextlib.contextmanager
def blas_single_thread():
    """Context manager limiting the BLAS/LAPACK thread pools of this process to one thread."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        log.warning("threadpoolctl not installed: BLAS thread count left unchanged")
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield
