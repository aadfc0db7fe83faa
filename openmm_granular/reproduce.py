"""The paper end to end: every protocol, then the report (``openmm-granular reproduce``).

Each protocol is a script of the repository's ``protocols/`` folder (its ``main(argv)``
run in this process, or in a worker process with ``workers > 1``) writing into
``<out>/<folder>/``, the groups of folders side by side on Dask workers when asked; a
protocol whose JSON summary is already there is skipped (the
summary is written last and atomically, so it marks a finished protocol: a killed
``reproduce`` resumes where it stopped, and the run files it left are reused by the
protocols themselves).  The parameter file each protocol used is copied beside its
outputs, with ``platform`` replaced when one is asked for.

``quick`` (the default) applies every parameter file's ``[quick]`` table: smaller
systems and fewer seeds through the same code, about 3 minutes on 2 CPU cores; the full
sizes (N = 4000, long records) are for a GPU or a cluster.

Reduced units throughout (σ, m, K, τ).
"""

from __future__ import annotations

import importlib.util
import json
import re
import time
from dataclasses import dataclass
from pathlib import Path

from . import protocol
from .report import write_report

__all__ = ["Protocol", "PROTOCOLS", "protocols_folder", "reproduce"]


@dataclass(frozen=True)
class Protocol:
    """One protocol of the reproduction.

    Attributes
    ----------
    name : str
        Its script is ``protocols/<name>.py``; its summary ``<name>[-quick].json``.
    config : str
        Its parameter file in ``protocols/``.
    folder : str
        Output sub-folder (the Fig. 3 protocols share one, and its run files).
    quick_seconds : float
        Typical ``--quick`` wall time on 2 cores (for the ETA only).
    """

    name: str
    config: str
    folder: str
    quick_seconds: float


#: Every protocol, in the order they run (fluid_state first: it runs the Fig. 3 study
#: that fig3a/b/c then read from its files).
PROTOCOLS = (
    Protocol("snapshots", "snapshots.toml", "snapshots", 40),
    Protocol("fig2a", "fig2a.toml", "fig2a", 40),
    Protocol("fig2a_inset", "fig2a_inset.toml", "fig2a_inset", 60),
    Protocol("fig2b", "fig2b.toml", "fig2b", 70),
    Protocol("fig2c", "fig2c.toml", "fig2c", 90),
    Protocol("chain_1d", "chain_1d.toml", "chain_1d", 60),
    Protocol("fluid_state", "fig3.toml", "fig3", 300),
    Protocol("fig3a", "fig3.toml", "fig3", 5),
    Protocol("fig3b", "fig3.toml", "fig3", 5),
    Protocol("fig3c", "fig3.toml", "fig3", 5),
)
_BY_NAME = {p.name: p for p in PROTOCOLS}


def protocols_folder(folder=None):
    """The folder of the protocol scripts: ``folder``, else the repository's ``protocols/``."""
    default = Path(__file__).resolve().parents[1] / "protocols"
    path = Path(folder) if folder is not None else default
    if not (path / "fig2a.py").exists():
        raise FileNotFoundError(
            f"no protocol scripts in {path}: install from a source checkout (pip install -e "
            f".) or pass the folder of the repository's protocols/")
    return path


def _select(only):
    if only is None:
        return list(PROTOCOLS)
    names = [n.strip() for n in (only.split(",") if isinstance(only, str) else only)]
    unknown = [n for n in names if n not in _BY_NAME]
    if unknown or not names:
        raise ValueError(f"only={only!r}: unknown protocol(s) {unknown}; choose from "
                         f"{', '.join(_BY_NAME)}")
    return [p for p in PROTOCOLS if p.name in names]


def _summary_path(out, p, quick):
    return Path(out) / p.folder / f"{protocol.output_name(p.name, quick)}.json"


def _made_by(path):
    """The code fingerprint of a summary ("unknown" for one without; None: no summary)."""
    try:
        return json.loads(Path(path).read_text()).get("code", "unknown")
    except FileNotFoundError:
        return None
    except (OSError, ValueError):
        return "unreadable"


def _config(source, target, platform):
    """Copy a parameter file beside the outputs, with ``platform = "..."`` replaced."""
    text = Path(source).read_text()
    if platform is not None:
        text = re.sub(r'(?m)^(platform\s*=\s*)"[^"]*"', rf'\g<1>"{platform}"', text)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(text)
    return target


def _run_one(script, argv):
    """Import a protocol script by its path and run its ``main(argv)``; its exit status."""
    spec = importlib.util.spec_from_file_location(f"_protocol_{Path(script).stem}", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return int(module.main(argv) or 0)


def reproduce(out, *, quick=True, only=None, platform=None, workers=1, scheduler=None,
              folder=None):
    """Run every protocol not yet done in ``out``, then write the report.

    Parameters
    ----------
    out : str or Path
        Output folder (one sub-folder per protocol; the report at its top).
    quick : bool
        The ``[quick]`` tables (default) or the full sizes.
    only : str or list of str, optional
        Protocol names (comma-separated string or list); default all.
    platform : str, optional
        OpenMM platform replacing each parameter file's ``platform``.
    workers : int
        Protocol groups (output folders) run at once, on a Dask ``LocalCluster`` of that
        many single-threaded worker processes (1: in this process, no Dask).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``): the groups run on its
        workers instead, the same code path; they must see ``out`` and the protocol
        scripts at the same paths (a shared file system).
    folder : str or Path, optional
        The protocol scripts (default: the repository's ``protocols/``).

    Returns
    -------
    dict
        :func:`~openmm_granular.report.write_report`'s result, plus ``ran`` and
        ``skipped`` (protocol names).
    """
    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers={workers!r} must be an integer >= 1")
    chosen = _select(only)
    scripts = protocols_folder(folder)
    if platform is not None:
        from .system import available_platforms

        if platform != "auto" and platform not in available_platforms():
            raise ValueError(f"platform={platform!r} is not available here; available: "
                             f"{', '.join(available_platforms())}")
    out = Path(out)
    todo, skipped = [], []
    for p in chosen:
        made = _made_by(_summary_path(out, p, quick))
        (skipped if made == protocol.code_fingerprint() else todo).append(p)
        if made not in (None, protocol.code_fingerprint()):
            protocol.say(f"{p.name}: its summary was made by other code ({made}); analysed "
                         f"again (complete run files are reused)")
    for p in skipped:
        protocol.say(f"{p.name}: done already ({_summary_path(out, p, quick)})")
    jobs = []
    for p in todo:
        config = _config(scripts / p.config, out / p.folder / p.config, platform)
        argv = ["--out", str(out / p.folder), "--config", str(config)]
        jobs.append((p, scripts / f"{p.name}.py", argv + (["--quick"] if quick else [])))
    _run_all(jobs, workers, scheduler, quick)
    result = write_report(out)
    result.update(ran=[p.name for p in todo], skipped=[p.name for p in skipped])
    return result


def _run_all(jobs, workers, scheduler, quick):
    """Run the jobs (one folder after another within a group), with progress and ETA."""
    total = sum(p.quick_seconds for p, _, _ in jobs)
    start, done_estimate = time.time(), 0.0

    def report(p, seconds, i):
        nonlocal done_estimate
        done_estimate += p.quick_seconds
        elapsed = time.time() - start
        eta = (elapsed / done_estimate * (total - done_estimate)) if done_estimate else 0
        protocol.say(f"[{i}/{len(jobs)}] {p.name}: finished in {seconds:.0f} s; "
                     + (f"about {eta / 60:.0f} min left" if i < len(jobs) else "all done"))

    if workers == 1 and scheduler is None:
        for i, (p, script, argv) in enumerate(jobs, 1):
            protocol.say(f"[{i}/{len(jobs)}] {p.name}: running ({'quick' if quick else 'full'})")
            t = time.time()
            _check(p, _run_one(script, argv))
            report(p, time.time() - t, i)
        return
    groups = {}
    for job in jobs:
        groups.setdefault(job[0].folder, []).append(job)
    from distributed import as_completed

    from .cluster import client as dask_client

    with dask_client(workers, scheduler) as client:
        futures = {client.submit(_run_group, group, pure=False): group
                   for group in groups.values()}
        i = 0
        for future in as_completed(futures):
            for (p, _, _), (status, seconds) in zip(futures[future], future.result()):
                i += 1
                _check(p, status)
                report(p, seconds, i)


def _run_group(group):
    """Run one folder's protocols in order (in a worker process)."""
    results = []
    for _, script, argv in group:
        t = time.time()
        results.append((_run_one(script, argv), time.time() - t))
    return results


def _check(p, status):
    if status != 0:
        raise RuntimeError(f"protocol {p.name} exited with status {status}")
