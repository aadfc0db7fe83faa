"""The Dask client every parallel path shares: a local cluster, or a running scheduler.

One code path for a laptop and a cluster: :func:`client` opens a ``LocalCluster`` of
``workers`` single-threaded processes (each task's OpenMM context takes its own threads),
or connects to the scheduler at ``scheduler`` (refused within a few seconds when it
cannot be reached, instead of hanging), and closes what it opened.
"""

from __future__ import annotations

from contextlib import contextmanager

__all__ = ["client"]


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
    with LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                      dashboard_address=":0" if dashboard else None) as cluster:
        with Client(cluster) as local:
            yield local
