"""The Dask client every parallel path shares: a local cluster, or a running scheduler.

One code path for a laptop and a cluster: :func:`client` opens a ``LocalCluster`` of
``workers`` single-threaded processes (each task's OpenMM context takes its own threads),
or connects to the scheduler at ``scheduler`` (refused within a few seconds when it
cannot be reached, instead of hanging), and closes what it opened.  Called from inside a
process that may not start processes of its own (a Dask worker, a daemonic process: e.g.
a protocol that runs a sweep, run by ``reproduce --workers 2``), the local cluster is one
worker thread in this process: the tasks run one after another, on the core this process
was given.
"""

from __future__ import annotations

import multiprocessing
from contextlib import contextmanager

__all__ = ["client", "nested"]


def nested():
    """Whether this process may not start worker processes (a Dask worker, or daemonic)."""
    try:
        from distributed import get_worker

        get_worker()
        return True
    except (ImportError, ValueError):
        return multiprocessing.current_process().daemon


@contextmanager
def client(workers=1, scheduler=None, *, dashboard=False):
    """A ``distributed.Client`` for the duration of a ``with`` block.

    Parameters
    ----------
    workers : int
        Processes of the local cluster (ignored with ``scheduler``).
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:8786``).
    dashboard : bool
        Serve the local cluster's dashboard (on a free port).
    """
    from distributed import Client, LocalCluster

    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers={workers!r} must be an integer >= 1")
    if scheduler is not None:
        try:
            connection = Client(scheduler, timeout="5s")
        except (OSError, TimeoutError) as exc:
            raise ValueError(f"scheduler={scheduler!r} cannot be reached: {exc}") from None
        with connection:
            yield connection
        return
    inside = nested()
    with LocalCluster(n_workers=1 if inside else int(workers), threads_per_worker=1,
                      processes=not inside,
                      dashboard_address=":0" if dashboard else None) as cluster:
        with Client(cluster) as local:
            yield local
