"""Parameter sweeps and ensembles of impulse runs on Dask (``openmm-granular sweep SPEC``).

A sweep is a base run, parameters to vary and seeds: one task per (combination, seed).
The task's kind is the base key ``task``:

- ``"impulse"`` (default): an impulse run (:func:`~openmm_granular.engine.run.impulse_run.run_impulse`) into
  a packing open in x, a hexagonal lattice or a jammed packing cut open
  (:func:`~openmm_granular.engine.model.jamming.open_x`); its row has the amplitude decay rate over
  the usable bins, and the regime-selected decay fits
  (:func:`~openmm_granular.analysis.attenuation.analyse`: exponential rate, power-law exponent,
  shock-time exponent, the chosen model and crossover) of that one run.  Ensemble: the
  Fig. 2 inset, rate against ε.
- ``"fluid"``: a fluctuating-state run exactly as the Fig. 3 study makes one
  (:mod:`~openmm_granular.paper.figure3`): a periodic jammed packing (``n``, ``pressure``,
  ``aspect``, ``force_tolerance``), hit at ``impact_speed`` or with the energy
  E_SW = ``energy_factor`` × E_PC (E_PC: the potential energy of the packing of the same
  n, aspect and seed jammed at ``compressed_pressure``; :func:`~openmm_granular.engine.model.impulse.
  impact_speed_for`), the drift removed, the currents j(k) recorded
  (:func:`~openmm_granular.workflow.tasks.fluid_spec`), then
  :func:`~openmm_granular.analysis.fluid.analyse`.  Its row has ``impact_speed`` (U_p, σ/τ),
  ``injected_energy`` (E_SW, K), ``E_PC`` (K), ``t_start`` (τ, the disintegration time),
  ``state_pressure`` (P, K/σ²), its ``contact_pressure`` part and ``temperature`` (K per
  grain), block averages with their ``_error``, the longitudinal ``sound_speed`` (c_L, σ/τ) and
  ``half_width_exponent`` (z of Γ_L ∝ k^z) with their fit errors, z's fit-range
  ``half_width_systematic`` (:func:`~openmm_granular.analysis.modes.half_width_exponent`), the number of
  propagating transverse peaks (``transverse_propagating``), ``largest_overlap`` (δ/σ;
  ``max_overlap`` is the parameter here) and ``note`` (why a number is missing).
  Ensemble: the Fig. 3b inset, c_L against E_SW over packings.  The square-wave strain
  of the Fig. 3 study is not part of it.

The tasks run on ``dask.distributed``, one code path (:func:`.cluster.client`): on the
``client`` given (a ``distributed.Client`` of one's own: a dask-jobqueue or Kubernetes
cluster; left open), on the workers of a running scheduler at ``scheduler``, or at Dask's
configured ``scheduler-address`` (``DASK_SCHEDULER_ADDRESS``), and otherwise on a
``LocalCluster`` of ``workers`` single-threaded processes.  Workers elsewhere must see the
output folder at the same path.

Every product goes through the sweep's store, ``<out>/store`` (:mod:`.store`,
:mod:`.products`): a run file appears under its final name
(``store/run/<label>-<key>.h5``, the label naming the varied values and the seed) only
once the run is complete; a task whose run is there with the same key (packing, every run
parameter, the code) is not recomputed, and one that was interrupted resumes from its
checkpoint (its partial file is named by the same key, so a partial run of other
parameters is never passed off as this one).  A worker that dies mid-task has the task
retried (Dask's ``retries``); the sweep ends with every run exactly once.  Jammed
packings are products too (``store/packing/``), so a rerun does not jam them again.  Each
task returns a small summary row (:func:`~.tasks.run_task`); the sweep writes
``index.csv`` (one row per run: parameters, seed, label, status, measured numbers, path;
``pandas.read_csv`` opens it, ``xarray.Dataset.from_dataframe`` from there) and
``ensemble.csv`` (per combination: ``seeds``, and for each measured quantity ``q`` the
mean over seeds, ``q_error`` its standard error s/√n and ``q_seeds`` the n seeds that
gave a value; in the index, ``q_error`` is the fit's own error instead), and, where a
varied key takes three or more values, ``scaling.csv`` (:func:`~.scaling.scaling`: the
exponent a of q ∝ x^a fitted to each seed's runs, its mean over seeds and error, and
each seed's value: the Fig. 2 inset's rate ∝ ε^a, the Fig. 3b inset's c_L ∝ E_SW^a) with
``scaling.png`` (:func:`~.scaling.plot_scaling`).

Before anything starts, the sweep says how many runs it has and their work (grains ×
duration summed over runs, in grain·τ); one of more than ``max_runs`` runs
(:data:`MAX_RUNS` = 10 000 unless ``[sweep] max_runs`` or ``--max-runs`` says more) is
refused.  Tasks are submitted in waves (:data:`WAVE_PER_WORKER` per worker), so that the
client holds a few futures, not one per run.

Spec (TOML or dict)::

    [sweep]
    out = "sweep"                 # output folder (relative: to the spec file)
    seeds = [0, 1, 2]
    max_runs = 10000              # the default: more runs are refused
    [base]                        # every run
    task = "impulse"              # the default; or "fluid"
    packing = "hexagonal"         # or "jammed" (periodic box cut open in x)
    nx = 200
    ny = 10
    impact_speed = 0.01
    duration = 400.0
    [vary]                        # lists, or ranges {start, stop, num[, log]}
    mass_disorder = [0.02, 0.05, 0.1]

A fluid sweep (the Fig. 3b inset: c_L against E_SW)::

    [sweep]
    seeds = [0, 1, 2, 3]
    [base]
    task = "fluid"                # packing = "jammed" implied
    n = 256
    pressure = 1e-6               # the fragile packing that is energised
    aspect = 4.0
    force_tolerance = 1e-2
    duration = 3000.0
    n_max = 8
    k_max = 0.6
    [vary]
    energy_factor = {start = 0.1, stop = 1.0, num = 4, log = true}

Keys of a fluid task beside the packing's, with their defaults (those of
``fig3.toml``): ``impact_speed`` (σ/τ) or ``energy_factor`` (E_SW/E_PC, > 0;
exactly one), ``compressed_pressure`` = 0.1, ``duration`` (τ, required),
``timestep_divisor`` = 100 (dt = t_c/divisor at U_p, >= 10), ``interval`` = 200,
``current_interval`` = 20, ``n_max`` = 24 (k = 2πn/L_x up to the bins' Nyquist limit:
small boxes need fewer), ``segment`` (reports per Welch segment; default an eighth of
the record), ``k_max`` (1/σ, end of the sound regime; default the lowest quarter of k),
``max_overlap`` = 1.0, ``platform`` = "auto" (Reference with the native plugin, else
CPU: :func:`openmm_granular.engine.law.system.platform_name`), ``threads``.  Every key is checked before
anything runs: its type, its range, and that it belongs to the task.

Threads: each OpenMM CPU context uses ``threads`` (a base or varied key, default 1), so
workers × threads should not exceed the cores (``--workers`` sets the workers of the
local cluster; on a cluster, the workers' ``--nthreads 1`` and the spec's ``threads``);
on GPUs use one worker per device (``CUDA_VISIBLE_DEVICES`` per worker) and
``platform = "CUDA"``.

Reduced units throughout: σ, m, K, τ; energies in K, pressures in K/σ², speeds in σ/τ.
"""

from __future__ import annotations

import csv
import itertools
import logging
import math
import os
import tomllib
from concurrent.futures import CancelledError
from pathlib import Path

import numpy as np

from .messages import console, console_level
from .store import check_writable
from .scaling import SCALED, SCALING_COLUMNS, plot_scaling, scalings
from .tasks import (DEFAULTS, FLUID_KEYS, PACKING_KEYS, QUANTITIES, RUN_KEYS, TASKS,
                    check_wavenumbers, run_task)

__all__ = ["load_spec", "tasks", "iter_tasks", "size", "MAX_RUNS", "sweep", "SweepInterrupted", "TASKS", "PACKING_KEYS", "RUN_KEYS", "FLUID_KEYS",
           "DEFAULTS", "QUANTITIES", "SCALED", "SCALING_COLUMNS", "run_task"]

_REQUIRED = dict(impulse=("packing", "impact_speed", "duration"),
                 fluid=("n", "pressure", "duration"))
_REQUIRED_PACKING = dict(hexagonal=("nx", "ny"), jammed=("n", "pressure"))


_log = logging.getLogger(__name__)

#: Runs a sweep may have unless its spec (``[sweep] max_runs``) or the caller says more.
MAX_RUNS = 10_000
#: Tasks submitted to Dask at once, per worker: the client holds only this many.
WAVE_PER_WORKER = 8


def _positive(v):
    return math.isfinite(v) and v > 0


#: Allowed values of the numeric keys: (test, what the message says).
_RANGES = dict(
    nx=(lambda v: v >= 1, ">= 1"), ny=(lambda v: v >= 1, ">= 1"),
    n=(lambda v: v >= 2, ">= 2 grains"), pressure=(_positive, "> 0 (K/σ²)"),
    aspect=(_positive, "> 0 (L_x / L_y)"), force_tolerance=(_positive, "> 0 (in P σ)"),
    mass_disorder=(lambda v: math.isfinite(v) and v >= 0, ">= 0"),
    impact_speed=(_positive, "> 0 (σ/τ)"), duration=(_positive, "> 0 (τ)"),
    interval=(lambda v: v >= 1, ">= 1 (steps)"), threads=(lambda v: v >= 1, ">= 1"),
    energy_factor=(_positive, "> 0 (E_SW / E_PC)"),
    compressed_pressure=(_positive, "> 0 (K/σ²)"),
    timestep_divisor=(lambda v: math.isfinite(v) and v >= 10, ">= 10 (dt = t_c / divisor)"),
    current_interval=(lambda v: v >= 1, ">= 1 (steps)"), n_max=(lambda v: v >= 1, ">= 1"),
    segment=(lambda v: v >= 4, ">= 4 (reports)"), k_max=(_positive, "> 0 (1/σ)"),
    max_overlap=(_positive, "> 0 (δ/σ)"),
)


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
        value = float(value)
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise ValueError(f"{where}.{key} = {value!r} must be {kind.__name__}")
    test, allowed = _RANGES.get(key, (None, None))
    if test is not None and not test(value):
        raise ValueError(f"{where}.{key} = {value!r} must be {allowed}")
    return value


def _max_runs(head):
    """The ``[sweep]`` table's keys checked; its ``max_runs`` (default :data:`MAX_RUNS`)."""
    extra = set(head) - {"out", "seeds", "max_runs"}
    if extra:
        raise ValueError(f"unknown key(s) {sorted(extra)} in [sweep]; known: out, seeds, "
                         f"max_runs")
    max_runs = head.get("max_runs", MAX_RUNS)
    if not isinstance(max_runs, int) or isinstance(max_runs, bool) or max_runs < 1:
        raise ValueError(f"sweep.max_runs = {max_runs!r} must be an integer >= 1")
    return max_runs


def _task_keys(task, kind):
    """The known keys (with types) of a task on a packing kind."""
    return dict(PACKING_KEYS[kind], **(FLUID_KEYS if task == "fluid" else RUN_KEYS))


def load_spec(spec):
    """A checked sweep spec: from a TOML file or a dict.

    Returns
    -------
    dict
        ``out`` (Path), ``seeds`` (list), ``base`` (dict, with ``task`` and the task's
        defaults for keys left out) and ``vary`` (dict of lists).

    Raises
    ------
    ValueError
        Naming the offending key: unknown, of the other task, wrong type, out of range,
        empty or repeated list, a key both in ``base`` and ``vary``, a required key
        missing, ``impact_speed`` and ``energy_factor`` both or neither (fluid), a
        duplicate key in the TOML file.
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
    max_runs = _max_runs(head)
    seeds = head.get("seeds", [0])
    if not isinstance(seeds, list) or not seeds or not all(
            isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds):
        raise ValueError(f"sweep.seeds = {seeds!r} must be a non-empty list of integers >= 0")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"sweep.seeds = {seeds!r} repeats a seed")
    both = set(base) & set(vary)
    if both:
        raise ValueError(f"key(s) {sorted(both)} both in [base] and [vary]: give each once")
    if "task" in vary:
        raise ValueError("vary.task: the task cannot be varied; run one sweep per task")
    base = dict(task=base.pop("task", "impulse"), **base)
    task = base["task"]
    if task not in TASKS:
        raise ValueError(f"base.task = {task!r} must be one of {sorted(TASKS)}")
    if task == "fluid":
        base.setdefault("packing", "jammed")
    kind = base.get("packing")
    if task == "fluid" and kind != "jammed":
        raise ValueError(f"base.packing = {kind!r}: a fluid task runs in a periodic jammed "
                         f"packing; give packing = 'jammed' or leave it out")
    if kind not in PACKING_KEYS:
        raise ValueError(f"base.packing = {kind!r} must be one of {sorted(PACKING_KEYS)}")
    known = _task_keys(task, kind)
    other = next(t for t in TASKS if t != task)
    for where, table in (("base", base), ("vary", vary)):
        for key in table:
            if key in ("packing", "task") and where == "base":
                continue
            if key not in known:
                if key in _task_keys(other, kind):
                    raise ValueError(f"{where}.{key}: a parameter of {other} tasks, not of "
                                     f"this {task} task (base.task = {task!r}); known: "
                                     f"{', '.join(sorted(known))}")
                raise ValueError(f"{where}.{key}: unknown parameter of a {kind} {task} sweep; "
                                 f"known: {', '.join(sorted(known))}")
    base = {k: (v if k in ("packing", "task") else _check_type("base", k, v, known[k]))
            for k, v in base.items()}
    vary = {k: [_check_type("vary", k, v, known[k]) for v in _values(k, value)]
            for k, value in vary.items()}
    given = set(base) | set(vary)
    missing = [k for k in dict.fromkeys(_REQUIRED[task] + _REQUIRED_PACKING[kind])
               if k not in given]
    if missing:
        raise ValueError(f"missing parameter(s) {missing} (in [base] or [vary])")
    if task == "fluid":
        energy = [k for k in ("impact_speed", "energy_factor") if k in given]
        if len(energy) != 1:
            raise ValueError(f"a fluid task needs exactly one of impact_speed (σ/τ) or "
                             f"energy_factor (E_SW / E_PC) in [base] or [vary]; got "
                             f"{energy or 'neither'}")
    for key, value in DEFAULTS[task].items():
        if key not in given:
            base[key] = value
    if task == "fluid":  # every (n, aspect, n_max) of the sweep, before any jamming
        def values(key, default):
            return vary.get(key, [base.get(key, default)])

        for n, aspect, n_max in itertools.product(values("n", None), values("aspect", 1.0),
                                                  values("n_max", None)):
            check_wavenumbers(n, aspect, n_max)
    out = Path(head.get("out", "sweep"))
    return dict(out=out if out.is_absolute() else root / out, seeds=seeds, base=base,
                vary=vary, max_runs=max_runs)


def iter_tasks(spec):
    """Every (parameters, seed, label) of a checked spec, in a fixed order, one at a time
    (a sweep of a million runs is never held in memory as a list)."""
    keys = list(spec["vary"])
    for combo in itertools.product(*(spec["vary"][k] for k in keys)):
        params = dict(spec["base"], **dict(zip(keys, combo)))
        label = "-".join(f"{k}{v:g}" if isinstance(v, float) else f"{k}{v}"
                         for k, v in zip(keys, combo)) or "base"
        for seed in spec["seeds"]:
            yield params, seed, f"{label}-seed{seed}"


def tasks(spec):
    """Every (parameters, seed, label) of a checked spec, in a fixed order (a list)."""
    return list(iter_tasks(spec))


def size(spec):
    """How many runs a checked spec makes, and their simulated work, before any starts.

    Returns
    -------
    (int, float)
        The number of runs (combinations × seeds) and the sum over runs of grains ×
        duration, in grain·τ (a measure of the work, proportional to the CPU time of runs
        of one time step; the grains of a hexagonal packing are nx × ny, of a jammed one n).
    """
    vary, base = spec["vary"], spec["base"]
    runs = math.prod(len(v) for v in vary.values()) * len(spec["seeds"])
    shape = [k for k in ("nx", "ny", "n", "duration") if k in vary]
    others = runs // max(1, math.prod(len(vary[k]) for k in shape))
    work = 0.0
    for combo in itertools.product(*(vary[k] for k in shape)):
        p = dict(base, **dict(zip(shape, combo)))
        grains = p["nx"] * p["ny"] if "nx" in p and "ny" in p else p.get("n", 0)
        work += grains * p["duration"]
    return runs, work * others


def _write_csv(path, rows):
    keys = list(dict.fromkeys(k for r in rows for k in r))
    partial = path.with_name(f"{path.name}.{os.getpid()}.partial")
    with open(partial, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    os.replace(partial, path)
    return path


class SweepInterrupted(RuntimeError):
    """A sweep that could not finish (its scheduler was lost); its complete runs are kept."""


def _ensemble(rows, varied, quantities):
    """Per combination of the varied keys: each quantity's mean over seeds, its standard
    error and the seeds that gave a value."""
    from ..analysis.ensemble import mean_and_error

    groups = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in varied), []).append(r)
    out = []
    for combo, members in groups.items():
        entry = dict(zip(varied, combo), seeds=len(members))
        for q in quantities:
            values = np.array([m.get(q, math.nan) for m in members], float)
            used = int(np.isfinite(values).sum())
            mean, error = mean_and_error(values) if used else (math.nan, math.nan)
            entry.update({q: mean, f"{q}_error": error, f"{q}_seeds": used})
        out.append(entry)
    return out


def _announce(spec, max_runs):
    """Say how many runs the sweep has and their work; refuse one beyond ``max_runs``."""
    runs, work = size(spec)
    combinations = runs // len(spec["seeds"])
    if _log.isEnabledFor(logging.DEBUG):  # a long list by its ends
        vary = {k: v if len(v) <= 6 else f"{len(v)} values, {v[0]!r} ... {v[-1]!r}"
                for k, v in spec["vary"].items()}
        _log.debug("sweep: into %s; base %s; vary %s; seeds %s", spec["out"], spec["base"],
                   vary, spec["seeds"])
    _log.info("sweep: %s runs (%s combinations × %d seeds), %.3g grain·τ of simulated "
              "time in all", f"{runs:,}", f"{combinations:,}", len(spec["seeds"]), work)
    limit = spec["max_runs"] if max_runs is None else max_runs
    if runs > limit:
        raise ValueError(f"the sweep has {runs:,} runs, more than max_runs = {limit:,}: "
                         f"narrow [vary], or allow it with [sweep] max_runs = {runs} (or "
                         f"--max-runs {runs})")
    return runs


def _shown(level, *task):
    """:func:`~.tasks.run_task` on a worker, its messages shown as the submitter's are."""
    with console(level):
        return run_task(*task)


def _results(client, spec, store, retries, progress, runs):
    """Submit the sweep's tasks in waves; each row by label as it completes."""
    from distributed import as_completed
    from tqdm.auto import tqdm

    level = console_level()  # the workers show the lines this process shows

    def submit(task):
        params, seed, label = task
        return client.submit(_shown, level, params, seed, label, str(store), retries=retries,
                             key=f"granular-run-{label}-{abs(hash(str(store)))}",
                             pure=False)

    todo = iter_tasks(spec)
    # the client holds one wave of futures, not one per run of the sweep
    wave = max(1, WAVE_PER_WORKER * max(1, len(client.scheduler_info()["workers"])))
    running = as_completed([submit(t) for t in itertools.islice(todo, wave)])
    rows = {}
    with tqdm(total=runs, unit="run", disable=None if progress else True,
              desc="sweep") as bar:
        try:
            for future in running:
                row = future.result()
                future.release()
                rows[row["label"]] = row
                if row["status"] == "failed":
                    _log.warning("sweep: seed %s of %s failed (%s); the others go on",
                                 row["seed"], row["label"], row["note"])
                bar.update(1)
                for task in itertools.islice(todo, 1):
                    running.add(submit(task))
        except CancelledError as exc:  # the scheduler went away: no worker can finish
            reason = (str(exc).splitlines() or [type(exc).__name__])[0]
            raise SweepInterrupted(
                f"the sweep lost its Dask scheduler ({reason}); every run completed "
                f"before is kept in {store}: run the sweep again to finish the rest "
                f"(complete runs are reused)") from None
    return rows


def sweep(spec, *, workers=2, scheduler=None, client=None, platform=None, retries=3,
          progress=True, max_runs=None):
    """Run a sweep on Dask; its results index (a list of rows, also ``<out>/index.csv``).

    Parameters
    ----------
    spec : str, Path or dict
        See the module docstring (:func:`load_spec` checks it before anything runs).
    workers : int
        Processes of the local cluster (ignored with ``client``, ``scheduler`` or a
        configured scheduler address).
    scheduler : str, optional
        Address of a running Dask scheduler; refused within a few seconds if unreachable.
        Default: Dask's configured ``scheduler-address`` (``DASK_SCHEDULER_ADDRESS``), if
        any, else a local cluster.
    client : distributed.Client, optional
        A client of one's own (a dask-jobqueue, Kubernetes or local cluster): the tasks
        run on it, and it is left open.  Not with ``scheduler``.
    platform : str, optional
        Replaces every run's platform.
    retries : int
        Times a task is retried after its worker dies.
    progress : bool
        The dashboard link and a progress bar over tasks (on a terminal).
    max_runs : int, optional
        The most runs allowed (default the spec's ``[sweep] max_runs``, else
        :data:`MAX_RUNS`).

    Returns
    -------
    list of dict

    Raises
    ------
    ValueError
        A bad spec, or one of more runs than ``max_runs`` (before anything starts: the
        count and the work, in grain·τ, are logged first); both ``client`` and
        ``scheduler``; a scheduler that cannot be reached.
    """
    from .cluster import client as dask_client

    spec = load_spec(spec)
    if platform is not None:
        spec["base"]["platform"] = platform
        spec["vary"].pop("platform", None)
    runs = _announce(spec, max_runs)
    check_writable(spec["out"], "sweep.out")  # before any cluster or run starts
    store = Path(spec["out"]) / "store"
    with dask_client(workers, scheduler, dashboard=progress, given=client) as connection:
        Path(spec["out"]).mkdir(parents=True, exist_ok=True)
        if progress and connection.dashboard_link:
            print(f"Dask dashboard: {connection.dashboard_link}")
        rows = _results(connection, spec, store, retries, progress, runs)
    ordered = [rows[label] for _, _, label in iter_tasks(spec)]
    _write_csv(Path(spec["out"]) / "index.csv", ordered)
    _write_csv(Path(spec["out"]) / "ensemble.csv", _ensemble(
        ordered, list(spec["vary"]), QUANTITIES[spec["base"]["task"]]))
    exponents = scalings(ordered, spec["vary"], spec["base"]["task"])
    if exponents:
        _write_csv(Path(spec["out"]) / "scaling.csv", exponents)
        plot_scaling(ordered, exponents, Path(spec["out"]) / "scaling.png")
    else:  # no varied key with three values: no scaling (and none left from another spec)
        for name in ("scaling.csv", "scaling.png"):
            (Path(spec["out"]) / name).unlink(missing_ok=True)
    return ordered
