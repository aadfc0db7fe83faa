"""The Dask client every parallel path shares: a client given, a scheduler, or a local cluster.

One code path for a laptop and a cluster.  :func:`client` chooses, first that applies:

1. ``given``: a ``distributed.Client`` the caller made (on a dask-jobqueue, Kubernetes
   or any other cluster), used as it is and left open;
2. ``scheduler``: the address of a running scheduler (``tcp://host:8786``), connected to
   (refused within a few seconds when it cannot be reached, instead of hanging);
3. Dask's configured scheduler address (``dask.config.get("scheduler-address")``, which
   the ``DASK_SCHEDULER_ADDRESS`` environment variable sets), as ``scheduler``;
4. a ``LocalCluster`` of ``workers`` single-threaded processes (each task's OpenMM
   context takes its own threads).

What it opened it closes.  Called from inside a process that may not start processes of
its own (a Dask worker, a daemonic process: e.g. a protocol that runs a sweep, run by
``reproduce --workers 2``), the local cluster is one worker thread in this process: the
tasks run one after another, on the core this process was given; the configured address
is not used there (a task waiting on tasks of its own scheduler could hold every worker).
"""

from __future__ import annotations

import logging
import multiprocessing
from contextlib import contextmanager

__all__ = ["client", "nested", "configured_scheduler"]

_log = logging.getLogger(__name__)


def nested():
    """Whether this process may not start worker processes (a Dask worker, or daemonic)."""
    try:
        from distributed import get_worker

        get_worker()
        return True
    except (ImportError, ValueError):
        return multiprocessing.current_process().daemon


def configured_scheduler():
    """Dask's configured scheduler address (``scheduler-address``; the environment
    variable ``DASK_SCHEDULER_ADDRESS`` sets it), or None."""
    import dask

    return dask.config.get("scheduler-address", None) or None


def _connect(scheduler, where):
    from distributed import Client

    try:
        connection = Client(scheduler, timeout="5s")
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"{where}={scheduler!r} cannot be reached: {exc}") from None
    _log.debug("dask: connected to the scheduler at %s (%s)", scheduler, where)
    return connection


@contextmanager
def client(workers=1, scheduler=None, *, dashboard=False, given=None):
    """A ``distributed.Client`` for the duration of a ``with`` block.

    Parameters
    ----------
    workers : int
        Processes of the local cluster (ignored with ``given``, ``scheduler`` or a
        configured scheduler address).
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:8786``).  Default: Dask's
        configured ``scheduler-address`` (:func:`configured_scheduler`), else a local
        cluster.
    dashboard : bool
        Serve the local cluster's dashboard (on a free port).
    given : distributed.Client, optional
        A client of the caller's: yielded as it is, and not closed.

    Raises
    ------
    ValueError
        ``workers`` not an integer >= 1; both ``given`` and ``scheduler``; a scheduler
        that cannot be reached (naming where its address came from).
    """
    from distributed import Client, LocalCluster

    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers={workers!r} must be an integer >= 1")
    if given is not None:
        if scheduler is not None:
            raise ValueError(f"client={given!r} and scheduler={scheduler!r}: give one")
        if not isinstance(given, Client):
            raise ValueError(f"client={given!r} must be a distributed.Client")
        _log.debug("dask: the client given (%s)", given)
        yield given
        return
    inside = nested()
    where = "scheduler"
    if scheduler is None and not inside:
        scheduler, where = configured_scheduler(), "dask.config scheduler-address"
    if scheduler is not None:
        with _connect(scheduler, where) as connection:
            yield connection
        return
    _log.debug("dask: a local cluster of %d worker %s", 1 if inside else int(workers),
               "thread in this process" if inside else "processes")
    with LocalCluster(n_workers=1 if inside else int(workers), threads_per_worker=1,
                      processes=not inside,
                      dashboard_address=":0" if dashboard else None) as cluster:
        with Client(cluster) as local:
            yield local
