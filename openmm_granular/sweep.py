"""Parameter sweeps and ensembles of impulse runs on Dask (``openmm-granular sweep SPEC``).

A sweep is a base run, parameters to vary and seeds: one task per (combination, seed),
each an impulse run (:func:`~openmm_granular.run.run_impulse`) on a packing built from the
parameters.  The tasks run on ``dask.distributed``: a ``LocalCluster`` of ``workers``
single-threaded processes by default, or the workers of a running scheduler at
``scheduler`` (they must see the output folder at the same path), one code path.

Each task writes its run file under a temporary name and renames it when the run is
complete, so a run file with the final name is always complete; a task whose file is
there (made with the same parameters and packing) is not recomputed, and one that was
interrupted resumes from its checkpoint.  A worker that dies mid-task has the task
retried (Dask's ``retries``); since a file appears only when its run is complete, the
sweep ends with every run exactly once.  Each task returns a small summary row; the
sweep writes ``index.csv`` (one row per run: parameters, seed, status, fitted numbers,
path; ``pandas.read_csv`` opens it, ``xarray.Dataset.from_dataframe`` from there) and
``ensemble.csv`` (mean ± standard error over seeds of each combination: the curves of
the Fig. 2 inset, rate against ε).

Spec (TOML or dict)::

    [sweep]
    out = "sweep"                 # output folder (relative: to the spec file)
    seeds = [0, 1, 2]
    [base]                        # every run
    packing = "hexagonal"         # or "jammed" (periodic box cut open in x)
    nx = 200
    ny = 10
    impact_speed = 0.01
    duration = 400.0
    [vary]                        # lists, or ranges {start, stop, num[, log]}
    mass_disorder = [0.02, 0.05, 0.1]

Threads: each OpenMM CPU context uses ``threads`` (a base or varied key, default 1), so
workers × threads should not exceed the cores; on GPUs use one worker per device
(``CUDA_VISIBLE_DEVICES`` per worker) and ``platform = "CUDA"``.

Reduced units throughout: σ, m, K, τ.
"""

from __future__ import annotations

import csv
import itertools
import math
import os
import time
import tomllib
from pathlib import Path

import numpy as np

__all__ = ["PACKING_KEYS", "RUN_KEYS", "load_spec", "tasks", "run_task", "sweep"]

#: Keys that build the packing, per kind, with their types.
PACKING_KEYS = dict(
    hexagonal=dict(nx=int, ny=int, orientation=str, mass_disorder=float,
                   mass_distribution=str),
    jammed=dict(n=int, pressure=float, aspect=float, force_tolerance=float),
)
#: Keys of the run itself.
RUN_KEYS = dict(impact_speed=float, duration=float, interval=int, platform=str, threads=int)
_REQUIRED = ("packing", "impact_speed", "duration")


def _values(key, value):
    """A varied parameter's list: a non-empty list, or a range table."""
    if isinstance(value, dict):
        unknown = set(value) - {"start", "stop", "num", "log"}
        if unknown or not {"start", "stop", "num"} <= set(value):
            raise ValueError(f"vary.{key}: a range needs start, stop, num (and optionally "
                             f"log); got {sorted(value)}")
        if int(value["num"]) != value["num"] or value["num"] < 1:
            raise ValueError(f"vary.{key}: num = {value['num']!r} must be an integer >= 1")
        space = np.geomspace if value.get("log") else np.linspace
        return [float(v) for v in space(value["start"], value["stop"], int(value["num"]))]
    if not isinstance(value, list) or not value:
        raise ValueError(f"vary.{key} = {value!r} must be a non-empty list or a range "
                         f"{{start, stop, num}}")
    if len(set(map(repr, value))) != len(value):
        raise ValueError(f"vary.{key} = {value!r} repeats a value")
    return list(value)


def _check_type(where, key, value, kind):
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise ValueError(f"{where}.{key} = {value!r} must be {kind.__name__}")
    return value


def load_spec(spec):
    """A checked sweep spec: from a TOML file or a dict.

    Returns
    -------
    dict
        ``out`` (Path), ``seeds`` (list), ``base`` (dict) and ``vary`` (dict of lists).

    Raises
    ------
    ValueError
        Naming the offending key: unknown, wrong type, empty or repeated list, a key both
        in ``base`` and ``vary``, a duplicate key in the TOML file.
    """
    root = Path.cwd()
    if not isinstance(spec, dict):
        path = Path(spec)
        root = path.resolve().parent
        try:
            with open(path, "rb") as f:
                spec = tomllib.load(f)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{path}: {exc}") from None
    unknown = set(spec) - {"sweep", "base", "vary"}
    if unknown:
        raise ValueError(f"unknown table(s) {sorted(unknown)}; a spec has [sweep], [base], "
                         f"[vary]")
    head, base, vary = spec.get("sweep", {}), dict(spec.get("base", {})), spec.get("vary", {})
    extra = set(head) - {"out", "seeds"}
    if extra:
        raise ValueError(f"unknown key(s) {sorted(extra)} in [sweep]; known: out, seeds")
    seeds = head.get("seeds", [0])
    if not isinstance(seeds, list) or not seeds or not all(
            isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds):
        raise ValueError(f"sweep.seeds = {seeds!r} must be a non-empty list of integers >= 0")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"sweep.seeds = {seeds!r} repeats a seed")
    both = set(base) & set(vary)
    if both:
        raise ValueError(f"key(s) {sorted(both)} both in [base] and [vary]: give each once")
    kind = base.get("packing")
    if kind not in PACKING_KEYS:
        raise ValueError(f"base.packing = {kind!r} must be one of {sorted(PACKING_KEYS)}")
    known = dict(PACKING_KEYS[kind], **RUN_KEYS)
    for where, table in (("base", base), ("vary", vary)):
        for key in table:
            if key == "packing" and where == "base":
                continue
            if key not in known:
                raise ValueError(f"{where}.{key}: unknown parameter of a {kind} sweep; "
                                 f"known: {', '.join(sorted(known))}")
    base = {k: (v if k == "packing" else _check_type("base", k, v, known[k]))
            for k, v in base.items()}
    vary = {k: [_check_type("vary", k, v, known[k]) for v in _values(k, value)]
            for k, value in vary.items()}
    missing = [k for k in _REQUIRED if k not in base and k not in vary]
    if missing:
        raise ValueError(f"missing parameter(s) {missing} (in [base] or [vary])")
    out = Path(head.get("out", "sweep"))
    return dict(out=out if out.is_absolute() else root / out, seeds=seeds, base=base,
                vary=vary)


def tasks(spec):
    """Every (parameters, seed, run file) of a checked spec, in a fixed order."""
    keys = list(spec["vary"])
    out = []
    for combo in itertools.product(*(spec["vary"][k] for k in keys)):
        params = dict(spec["base"], **dict(zip(keys, combo)))
        label = "-".join(f"{k}{v:g}" if isinstance(v, float) else f"{k}{v}"
                         for k, v in zip(keys, combo)) or "base"
        for seed in spec["seeds"]:
            out.append((params, seed, Path(spec["out"]) / f"{label}-seed{seed}.h5"))
    return out


def _packing(params, seed):
    from .jamming import jammed, open_x
    from .lattices import hexagonal

    p = {k: v for k, v in params.items() if k in PACKING_KEYS[params["packing"]]}
    if params["packing"] == "hexagonal":
        return hexagonal(p.pop("nx"), p.pop("ny"), seed=seed, **p)
    return open_x(jammed(p.pop("n"), p.pop("pressure"), seed=seed, **p), room=(30.0, 20.0))


def run_task(params, seed, path):
    """One run of a sweep: reuse, resume or run it; its summary row (a small dict).

    The run is written to ``<path>.partial.h5`` and renamed to ``path`` once complete.
    """
    from .attenuation import profile_of_run
    from .fits import fit_exponential
    from .lattices import grain_spacing
    from .run import checkpoint_path, complete_run, resume_run, run_impulse

    from .integrators import default_timestep
    from .runfile import load_run

    path = Path(path)
    partial = path.with_name(path.stem + ".partial.h5")
    packing = _packing(params, seed)
    speed = float(params["impact_speed"])
    dt = float(default_timestep(speed, packing.masses))
    run = dict(impact_speed=speed, dt=dt, steps=int(np.ceil(params["duration"] / dt)),
               interval=int(params.get("interval", 50)), platform=params.get("platform", "CPU"))
    start = time.time()
    data = complete_run(path, packing, **run)
    status = "reused"
    if data is None:
        status = "ran"
        if complete_run(partial, packing, **run) is not None:
            status = "finished"  # complete, but killed before its rename
        elif partial.exists() and checkpoint_path(partial).exists():
            try:
                resume_run(partial)
                status = "resumed"
            except (ValueError, OSError):
                pass
        if status == "ran":
            path.parent.mkdir(parents=True, exist_ok=True)
            run_impulse(packing, speed, dt=dt, steps=run["steps"], interval=run["interval"],
                        platform=run["platform"],
                        threads=params.get("threads", 1 if run["platform"] == "CPU" else None),
                        output=partial, overwrite=True)
        os.replace(partial, path)
        checkpoint_path(partial).unlink(missing_ok=True)
        data = load_run(path)
    thermo = data["thermo"]
    row = dict(params, seed=seed, status=status, path=str(path),
               energy_drift=float(np.max(np.abs(thermo["drift"]))),
               max_overlap=float(np.max(thermo["max_overlap"])),
               seconds=time.time() - start, amplitude_rate=math.nan,
               amplitude_rate_error=math.nan)
    prof = profile_of_run(data, spacing=grain_spacing(packing))
    use = prof.usable
    if use.sum() >= 3:
        fit = fit_exponential(prof.distance[use], prof.amplitude[use])
        row.update(amplitude_rate=fit.value, amplitude_rate_error=fit.error)
    return row


def _write_csv(path, rows):
    keys = list(dict.fromkeys(k for r in rows for k in r))
    partial = path.with_name(path.name + ".partial")
    with open(partial, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    os.replace(partial, path)
    return path


def _ensemble(rows, varied):
    groups = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in varied), []).append(r)
    out = []
    for combo, members in groups.items():
        rates = np.array([m["amplitude_rate"] for m in members], float)
        ok = rates[np.isfinite(rates)]
        out.append(dict(zip(varied, combo), seeds=len(members),
                        amplitude_rate=float(ok.mean()) if ok.size else math.nan,
                        amplitude_rate_error=float(ok.std(ddof=1) / np.sqrt(ok.size))
                        if ok.size > 1 else math.nan))
    return out


def sweep(spec, *, workers=2, scheduler=None, platform=None, retries=3, progress=True):
    """Run a sweep on Dask; its results index (a list of rows, also ``<out>/index.csv``).

    Parameters
    ----------
    spec : str, Path or dict
        See the module docstring (:func:`load_spec` checks it before anything runs).
    workers : int
        Processes of the local cluster (ignored with ``scheduler``).
    scheduler : str, optional
        Address of a running Dask scheduler; refused within a few seconds if unreachable.
    platform : str, optional
        Replaces every run's platform.
    retries : int
        Times a task is retried after its worker dies.
    progress : bool
        The dashboard link and a progress bar over tasks (on a terminal).

    Returns
    -------
    list of dict
    """
    from distributed import as_completed
    from tqdm.auto import tqdm

    from .cluster import client as dask_client

    spec = load_spec(spec)
    if platform is not None:
        spec["base"]["platform"] = platform
        spec["vary"].pop("platform", None)
    todo = tasks(spec)
    rows = {}
    with dask_client(workers, scheduler, dashboard=progress) as client:
        Path(spec["out"]).mkdir(parents=True, exist_ok=True)
        if progress and client.dashboard_link:
            print(f"Dask dashboard: {client.dashboard_link}")
        futures = [client.submit(run_task, params, seed, str(path), retries=retries,
                                 key=f"granular-run-{path.stem}-{abs(hash(str(path)))}",
                                 pure=False)
                   for params, seed, path in todo]
        with tqdm(total=len(futures), unit="run", disable=None if progress else True,
                  desc="sweep") as bar:
            for future in as_completed(futures):
                row = future.result()
                rows[row["path"]] = row
                bar.update(1)
    ordered = [rows[str(path)] for _, _, path in todo]
    _write_csv(Path(spec["out"]) / "index.csv", ordered)
    _write_csv(Path(spec["out"]) / "ensemble.csv", _ensemble(ordered, list(spec["vary"])))
    return ordered
