"""The paper end to end: every protocol, then the report (``openmm-granular reproduce``).

Each protocol of the registry (:mod:`.registry`) runs in this process (or in a worker
process with ``workers > 1``, the groups of output folders side by side on Dask
workers), writing into ``<out>/<folder>/``.  Its parameter file is the one in that
folder: copied from the package the first time (with ``platform`` replaced when one is
asked for), kept afterwards, so an edit there is what the next run uses.

A protocol whose summary is there and carries today's key
(:func:`.protocol.summary_key`: the parameter file's text, the code of its module and
of everything it imports, what ``"auto"`` stands for here) is reused; otherwise it runs
again, and the log says which ingredient changed.  Its products (packings, run files,
strain records) are reused by the store whenever their own keys match: a killed
``reproduce`` resumes where it stopped.

``quick`` (the default) applies every parameter file's ``[quick]`` table: smaller
systems and fewer seeds through the same code, about 3 minutes on 2 CPU cores; the full
sizes (N = 4000, long records) are for a GPU or a cluster.

Reduced units throughout (σ, m, K, τ).
"""

from __future__ import annotations

import json
import logging
import re
import time
from pathlib import Path

from ..workflow.messages import console, console_level
from ..workflow.store import check_writable
from . import protocol, registry
from .report import write_report

__all__ = ["reproduce", "status"]

_log = logging.getLogger(__name__)


def _summary_path(out, p, quick):
    return Path(out) / p.folder / f"{protocol.output_name(p.name, quick)}.json"


def status(out, p, quick):
    """Whether protocol ``p``'s summary in ``out`` can be reused: (bool, reason)."""
    path = _summary_path(out, p, quick)
    config = Path(out) / p.folder / Path(p.config).name
    try:
        summary = json.loads(path.read_text())
    except FileNotFoundError:
        return False, "no summary yet"
    except (OSError, ValueError):
        return False, f"its summary {path} is unreadable"
    if not config.is_file():
        return False, f"no parameter file {config}"
    key = protocol.summary_key(p.name, config, quick=quick, module=p.module)
    if summary.get("key") == key.digest:
        return True, f"done already ({path})"
    changed = key.differences(summary.get("made_from"))
    return False, f"its summary was made from other {', '.join(changed) or 'inputs'}"


def _config(source, target, platform):
    """The parameter file of an output folder: copied from ``source`` if absent, kept
    otherwise (a user's edit there is the folder's parameters); ``platform = "..."``
    replaced in it when one is asked for."""
    target.parent.mkdir(parents=True, exist_ok=True)
    text = target.read_text() if target.is_file() else Path(source).read_text()
    if platform is not None:
        text = re.sub(r'(?m)^(platform\s*=\s*)"[^"]*"', rf'\g<1>"{platform}"', text)
    if not target.is_file() or target.read_text() != text:
        target.write_text(text)
    return target


def reproduce(out, *, quick=True, only=None, platform=None, workers=1, scheduler=None,
              client=None, progress=True, protocols=None):
    """Run every protocol not yet done in ``out``, then write the report.

    Parameters
    ----------
    out : str or Path
        Output folder (one sub-folder per protocol; the report at its top).
    quick : bool
        The ``[quick]`` tables (default) or the full sizes.
    only : str or list of str, optional
        Protocol names (comma-separated string or list); default: every protocol of the
        paper (:data:`.registry.DEFAULT`).
    platform : str, optional
        OpenMM platform replacing each parameter file's ``platform``.
    workers : int
        Protocol groups (output folders) run at once, on a Dask ``LocalCluster`` of that
        many single-threaded worker processes, or (``workers > 1``) at Dask's configured
        ``scheduler-address`` (``DASK_SCHEDULER_ADDRESS``) when one is set (1, with no
        ``scheduler`` or ``client``: in this process, no Dask).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``): the groups run on its
        workers instead, the same code path; they must see ``out`` at the same path (a
        shared file system) and have this package installed.
    client : distributed.Client, optional
        A client of one's own (a dask-jobqueue or Kubernetes cluster): the groups run on
        its workers, as with ``scheduler``, and it is left open.  Not with ``scheduler``.
    progress : bool
        The protocols' progress bars (on a terminal); False passes ``--no-progress`` to
        each.
    protocols : sequence of Protocol, optional
        Protocols of one's own to run instead of the registry's (``only`` is ignored).

    Returns
    -------
    dict
        :func:`~openmm_granular.paper.report.write_report`'s result, plus ``ran`` and
        ``skipped`` (protocol names).
    """
    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers={workers!r} must be an integer >= 1")
    chosen = list(protocols) if protocols is not None else registry.select(only)
    if platform is not None:
        from ..engine.law.system import available_platforms

        if platform != "auto" and platform not in available_platforms():
            raise ValueError(f"platform={platform!r} is not available here; available: "
                             f"{', '.join(available_platforms())}")
    out = Path(out)
    check_writable(out)  # before any protocol runs, not at its first file
    todo, skipped, jobs = [], [], []
    for p in chosen:
        config = _config(registry.config_path(p), out / p.folder / Path(p.config).name,
                         platform)
        done, reason = status(out, p, quick)
        _log.info("%s: %s%s", p.name, reason,
                  "" if done else "; running it (products whose keys match are reused)")
        if done:
            skipped.append(p)
            continue
        todo.append(p)
        argv = ["--out", str(out / p.folder), "--config", str(config)]
        jobs.append((p, argv + (["--quick"] if quick else [])
                     + ([] if progress else ["--no-progress"])))
    _run_all(jobs, workers, scheduler, client, quick)
    result = write_report(out)
    result.update(ran=[p.name for p in todo], skipped=[p.name for p in skipped])
    return result


def _typical_seconds(p, quick):
    """The registry's typical wall time of protocol ``p`` at the chosen size (s)."""
    return p.quick_seconds if quick else p.full_seconds


def time_left(running, waiting, slots):
    """Wall time until the last job ends, when the ``waiting`` ones go, in the order
    given, each to whichever of ``slots`` workers frees first.

    Parameters
    ----------
    running : list of float
        Time left of each job running now (s).
    waiting : list of float
        Duration of each job not started (s).
    slots : int
        Jobs that run at once.

    Examples
    --------
    Two workers, one with 500 s left of a long job, the other free; 700, 300 and 100 s
    waiting: the free worker takes the 700 s job, the 300 s one goes to the other when it
    frees at 500 s, the 100 s one to the first at 700 s; all done at 800 s:

    >>> time_left([500.0], [700.0, 300.0, 100.0], 2)
    800.0
    >>> time_left([], [700.0, 300.0, 100.0], 1)  # one after another
    1100.0
    """
    free = sorted(list(running) + [0.0] * max(0, slots - len(running)))
    for seconds in waiting:
        free[0] += seconds
        free.sort()
    return max(free, default=0.0)


def _run_all(jobs, workers, scheduler, given, quick):
    """Run the jobs, with progress and ETA: in registry order in this process, or one
    group (an output folder, its protocols in registry order) per task on Dask, the
    longest groups first (the greedy rule for a short total wall time).  The ETA plays
    the rest of that schedule out with the registry's typical times, scaled by how the
    finished protocols' times compared with theirs."""
    typical = {p.name: _typical_seconds(p, quick) for p, _ in jobs}
    taken = {"seconds": 0.0, "typical": 0.0}  # of the protocols finished

    def report(p, seconds, i, running, waiting, slots):
        """``running``: (start time, protocols) of each group running; ``waiting``: groups."""
        taken["seconds"] += seconds
        taken["typical"] += typical[p.name]
        speed = taken["seconds"] / taken["typical"] if taken["typical"] else 1.0
        now = time.time()
        left = time_left([max(0.0, speed * sum(typical[q.name] for q in group) - (now - t0))
                          for t0, group in running],
                         [speed * sum(typical[q.name] for q in group) for group in waiting],
                         slots)
        _log.info("[%d/%d] %s: finished in %.0f s; %s", i, len(jobs), p.name, seconds,
                  f"about {left / 60:.0f} min left" if i < len(jobs) else "all done")

    if workers == 1 and scheduler is None and given is None:
        for i, (p, argv) in enumerate(jobs, 1):
            _log.info("[%d/%d] %s: running (%s)", i, len(jobs), p.name,
                      "quick" if quick else "full")
            t = time.time()
            _check(p, registry.run(p, argv))
            report(p, time.time() - t, i, [], [[q] for q, _ in jobs[i:]], 1)
        return
    groups = {}
    for job in jobs:
        groups.setdefault(job[0].folder, []).append(job)
    from distributed import as_completed

    from ..workflow.cluster import client as dask_client

    waiting = sorted(groups.values(), reverse=True,
                     key=lambda group: sum(_typical_seconds(p, quick) for p, _ in group))
    with dask_client(workers, scheduler, given=given) as client:
        # one group a worker thread, the next submitted as one ends: the scheduler's own
        # order (priorities, a second task queued on a busy worker) would not keep ours
        futures, running = {}, as_completed()
        slots = sum(client.nthreads().values()) or 1

        def submit():
            group = waiting.pop(0)
            future = client.submit(_run_group, group, console_level(), pure=False)
            futures[future] = (time.time(), group)
            running.add(future)

        for _ in range(min(len(waiting), slots)):
            submit()
        i = 0
        for future in running:
            _, group = futures.pop(future)
            if waiting:
                submit()
            for (p, _), (code, seconds) in zip(group, future.result()):
                i += 1
                _check(p, code)
                report(p, seconds, i,
                       [(t0, [q for q, _ in g]) for t0, g in futures.values()],
                       [[q for q, _ in g] for g in waiting], slots)


def _run_group(group, level=None):
    """Run one folder's protocols in order (in a worker process), its messages shown at
    ``level`` (:func:`~openmm_granular.workflow.messages.console`)."""
    results = []
    with console(level):
        for p, argv in group:
            t = time.time()
            results.append((registry.run(p, argv), time.time() - t))
    return results


def _check(p, status):
    if status != 0:
        raise RuntimeError(f"protocol {p.name} exited with status {status}")
