"""The Dask cluster a study runs on: an embedded LocalCluster, or an existing scheduler.

The embedded cluster is one single-threaded worker process per core, every server listening
on 127.0.0.1 only, without a dashboard.  A worker keeps its compiled engines for its whole life (they are
cached per process), so each worker compiles (or loads from the on-disk cache) once per study.
"""

from __future__ import annotations

import logging
import os
from contextlib import contextmanager

from neuroarm.errors import ConfigError


QUIET = {
    # no statistical profiler sampling the workers' stacks every 10 ms
    "distributed.worker.profile.enabled": False,
    # the servers' watch on their own event loop, the system monitor (the dashboard's CPU and
    # network figures) and the memory watch of each worker wake up less often: at Dask's
    # defaults (20 ms, 500 ms, 100 ms) an idle two-worker cluster takes 8 % of a core, here 1.5 %
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
}
"""Settings of the embedded cluster (a cluster given by ``--scheduler`` keeps its own); with
them no dashboard either (the scheduler's small HTTP server of health and metrics)."""


def cpu_count() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def worker_count(client) -> int:
    """Threads of a Dask cluster (at least 1); 1 without a cluster."""
    return 1 if client is None else max(1, sum(client.nthreads().values()))


def check_choice(workers: int | None, scheduler: str | None) -> None:
    if workers is not None and scheduler is not None:
        raise ConfigError("--workers and --scheduler exclude each other: the scheduler's cluster has its "
                          "own workers; give one of them")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be >= 1; got {workers}")
    if scheduler is not None and "://" not in scheduler:
        raise ConfigError(f"--scheduler expects an address such as tcp://127.0.0.1:8786; got {scheduler!r}")


@contextmanager
def open_client(workers: int | None = None, scheduler: str | None = None):
    """A ``distributed.Client``: connected to ``scheduler``, or to a new LocalCluster of
    ``workers`` processes (default: one per core), closed on exit.

    The local workers are started with ``multiprocessing``'s spawn: a script that calls this
    must keep its top level under ``if __name__ == "__main__":``.
    """
    check_choice(workers, scheduler)
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as err:
            raise ConfigError(f"--scheduler {scheduler}: cannot reach the scheduler ({err}); start one with "
                              f"'dask scheduler' or leave --scheduler out for a local cluster") from None
        try:
            yield client
        finally:
            client.close()
        return
    import dask

    with dask.config.set(QUIET):
        cluster = LocalCluster(n_workers=workers or cpu_count(), threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None, silence_logs=logging.ERROR,
                               scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"})
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()
