"""The Dask clients of every distributed job: sweeps, robustness runs, the proofs of ``hmcacc verify``.

:func:`make_client` connects to a running scheduler or starts a local cluster of single-threaded
worker processes; :class:`LazyClient` makes one only when the first piece of work is mapped, so a
job with nothing to distribute starts none.
"""

from __future__ import annotations

import logging
import os

from .validation import ParameterError

__all__ = ["make_client", "LazyClient"]

log = logging.getLogger(__name__)


def make_client(scheduler: str | None = None, workers: int | None = None):
    """A :class:`distributed.Client`: of the scheduler at ``scheduler`` (``tcp://host:port``), or
    of a new :class:`distributed.LocalCluster` with ``workers`` single-threaded worker processes
    (default: one per core)."""
    from distributed import Client, LocalCluster
    if not log.isEnabledFor(logging.INFO):
        logging.getLogger("distributed").setLevel(logging.WARNING)     # its own INFO lines otherwise
    if scheduler is not None:
        if workers is not None:
            raise ParameterError(f"--workers applies to a local cluster only, got --scheduler {scheduler}")
        try:
            return Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise ParameterError(f"--scheduler {scheduler!r}: cannot connect ({exc})") from None
    n = (os.cpu_count() or 1) if workers is None else workers
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ParameterError(f"--workers must be an integer >= 1, got {workers!r}")
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0")
    return Client(cluster)


class LazyClient:
    """A distributed ``map`` whose client is made at the first call (:func:`make_client`): a local
    cluster takes seconds to start, and a job with nothing to distribute needs none. With a
    ``scheduler`` it connects at once, to know its workers."""

    def __init__(self, scheduler: str | None = None, workers: int | None = None):
        self.scheduler, self.n = scheduler, (workers or os.cpu_count() or 1)
        self.client = None if scheduler is None else self._connect()

    def _connect(self):
        return make_client(self.scheduler, None if self.scheduler is not None else self.n)

    def workers(self) -> int:
        """Number of workers (of the scheduler, or the local cluster's to be)."""
        if self.client is not None:
            return max(len(self.client.scheduler_info().get("workers", {})), 1)
        return self.n

    def map(self, f, xs) -> list:
        """``[f(x) for x in xs]`` on the cluster."""
        if self.client is None:
            self.client = self._connect()
        return self.client.gather(self.client.map(f, list(xs), pure=False))

    def close(self) -> None:
        """Close the client, and the local cluster it started."""
        if self.client is None:
            return
        cluster = getattr(self.client, "cluster", None)
        self.client.close()
        if cluster is not None and self.scheduler is None:
            cluster.close()
        self.client = None
