"""Parameter sweeps and ensembles of impulse runs on Dask (``openmm-granular sweep SPEC``).

A sweep is a base run, parameters to vary and seeds: one task per (combination, seed).
The task's kind is the base key ``task``:

- ``"impulse"`` (default): an impulse run (:func:`~openmm_granular.run.run_impulse`) into
  a packing open in x, a hexagonal lattice or a jammed packing cut open
  (:func:`~openmm_granular.jamming.open_x`); its row has the amplitude decay rate over
  the usable bins, and the regime-selected decay fits
  (:func:`~openmm_granular.attenuation.analyse`: exponential rate, power-law exponent,
  shock-time exponent, the chosen model and crossover) of that one run.  Ensemble: the
  Fig. 2 inset, rate against ε.
- ``"fluid"``: a fluctuating-state run exactly as the Fig. 3 study makes one
  (:mod:`~openmm_granular.figure3`): a periodic jammed packing (``n``, ``pressure``,
  ``aspect``, ``force_tolerance``), hit at ``impact_speed`` or with the energy
  E_SW = ``energy_factor`` × E_PC (E_PC: the potential energy of the packing of the same
  n, aspect and seed jammed at ``compressed_pressure``; :func:`~openmm_granular.figure3.
  impact_speed_for`), the drift removed, the currents j(k) recorded
  (:func:`~openmm_granular.figure3.run_settings`), then
  :func:`~openmm_granular.fluid.analyse`.  Its row has ``impact_speed`` (U_p, σ/τ),
  ``injected_energy`` (E_SW, K), ``E_PC`` (K), ``t_start`` (τ, the disintegration time),
  ``state_pressure`` (P, K/σ²), its ``contact_pressure`` part and ``temperature`` (K per
  grain), block averages with their ``_error``, the longitudinal ``sound_speed`` (c_L, σ/τ) and
  ``half_width_exponent`` (z of Γ_L ∝ k^z) with their fit errors, z's fit-range
  ``half_width_systematic`` (:func:`~openmm_granular.spectra.half_width_exponent`), the number of
  propagating transverse peaks (``transverse_propagating``), ``largest_overlap`` (δ/σ;
  ``max_overlap`` is the parameter here) and ``note`` (why a number is missing).
  Ensemble: the Fig. 3b inset, c_L against E_SW over packings.  The square-wave strain
  of the Fig. 3 study is not part of it.

The tasks run on ``dask.distributed``: a ``LocalCluster`` of ``workers`` single-threaded
processes by default, or the workers of a running scheduler at ``scheduler`` (they must
see the output folder at the same path), one code path.

Each task writes its run file under a temporary name and renames it when the run is
complete, so a run file with the final name is always complete; a task whose file is
there (made with the same parameters and packing) is not recomputed, and one that was
interrupted resumes from its checkpoint (kept only if the resumed file matches the
task's parameters).  A worker that dies mid-task has the task retried (Dask's
``retries``); since a file appears only when its run is complete, the sweep ends with
every run exactly once.  Jammed packings are cached under ``<out>/packings`` (written
under a temporary name, then renamed), so a rerun does not jam them again.  Each task
returns a small summary row; the sweep writes ``index.csv`` (one row per run:
parameters, seed, status, measured numbers, path; ``pandas.read_csv`` opens it,
``xarray.Dataset.from_dataframe`` from there) and ``ensemble.csv`` (per combination:
``seeds``, and for each measured quantity ``q`` the mean over seeds, ``q_error`` its
standard error s/√n and ``q_seeds`` the n seeds that gave a value; in the index,
``q_error`` is the fit's own error instead), and, where a varied key takes three or more
values, ``scaling.csv`` (:func:`scaling`: the exponent a of q ∝ x^a fitted to each seed's
runs, its mean over seeds and error, and each seed's value: the Fig. 2 inset's rate ∝
ε^a, the Fig. 3b inset's c_L ∝ E_SW^a) with ``scaling.png`` (:func:`plot_scaling`).

Spec (TOML or dict)::

    [sweep]
    out = "sweep"                 # output folder (relative: to the spec file)
    seeds = [0, 1, 2]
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
``protocols/fig3.toml``): ``impact_speed`` (σ/τ) or ``energy_factor`` (E_SW/E_PC, > 0;
exactly one), ``compressed_pressure`` = 0.1, ``duration`` (τ, required),
``timestep_divisor`` = 100 (dt = t_c/divisor at U_p, >= 10), ``interval`` = 200,
``current_interval`` = 20, ``n_max`` = 24 (k = 2πn/L_x up to the bins' Nyquist limit:
small boxes need fewer), ``segment`` (reports per Welch segment; default an eighth of
the record), ``k_max`` (1/σ, end of the sound regime; default the lowest quarter of k),
``max_overlap`` = 1.0, ``platform`` = "auto" (Reference with the native plugin, else
CPU: :func:`openmm_granular.system.platform_name`), ``threads``.  Every key is checked before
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
import hashlib
import itertools
import json
import math
import os
import time
import tomllib
from pathlib import Path

import numpy as np

from .theory import PRESSURE_ENERGY_EXPONENT, SOUND_ENERGY_EXPONENT

__all__ = ["TASKS", "PACKING_KEYS", "RUN_KEYS", "FLUID_KEYS", "DEFAULTS", "QUANTITIES",
           "SCALED", "SCALING_COLUMNS", "REFERENCE_EXPONENTS", "load_spec", "tasks", "run_task",
           "scaling", "plot_scaling", "sweep"]

#: The kinds of task (base key ``task``).
TASKS = ("impulse", "fluid")
#: Keys that build the packing, per kind, with their types.
PACKING_KEYS = dict(
    hexagonal=dict(nx=int, ny=int, orientation=str, mass_disorder=float,
                   mass_distribution=str),
    jammed=dict(n=int, pressure=float, aspect=float, force_tolerance=float),
)
#: Keys of an impulse run.
RUN_KEYS = dict(impact_speed=float, duration=float, interval=int, platform=str, threads=int)
#: Keys of a fluid-state run (beside the jammed packing's).
FLUID_KEYS = dict(impact_speed=float, energy_factor=float, compressed_pressure=float,
                  duration=float, timestep_divisor=float, interval=int, current_interval=int,
                  n_max=int, segment=int, k_max=float, max_overlap=float, platform=str,
                  threads=int)
#: Defaults filled in for keys a spec leaves out (fluid: those of ``protocols/fig3.toml``).
DEFAULTS = dict(impulse=dict(interval=50, platform="auto"),
                fluid=dict(compressed_pressure=0.1, timestep_divisor=100.0, interval=200,
                           current_interval=20, n_max=24, max_overlap=1.0, platform="auto"))
#: The measured numbers of a row that ``ensemble.csv`` averages over seeds, per task.
QUANTITIES = dict(
    impulse=("amplitude_rate", "exponential_rate", "power_exponent", "shock_time_exponent"),
    fluid=("injected_energy", "impact_speed", "state_pressure", "contact_pressure",
           "temperature", "sound_speed",
           "half_width_exponent"))
#: The quantities :func:`sweep` scales against each varied key in ``scaling.csv``; a fluid
#: sweep's energy key (``energy_factor``, ``impact_speed``) is replaced by the row's
#: ``injected_energy`` (E_SW, K), the abscissa of the Fig. 3b inset.
SCALED = dict(impulse=("amplitude_rate", "exponential_rate"),
              fluid=("state_pressure", "contact_pressure", "temperature", "sound_speed"))
#: The columns of a :func:`scaling` row beside the other varied keys' values.
SCALING_COLUMNS = ("x", "quantity", "exponent", "exponent_error", "seed_error", "fit_error",
                   "seeds", "per_seed")
_ENERGY_KEYS = ("energy_factor", "impact_speed")
_REQUIRED = dict(impulse=("packing", "impact_speed", "duration"),
                 fluid=("n", "pressure", "duration"))
_REQUIRED_PACKING = dict(hexagonal=("nx", "ny"), jammed=("n", "pressure"))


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
        from .figure3 import check_wavenumbers

        def values(key, default):
            return vary.get(key, [base.get(key, default)])

        for n, aspect, n_max in itertools.product(values("n", None), values("aspect", 1.0),
                                                  values("n_max", None)):
            check_wavenumbers(n, aspect, n_max)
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


def _jammed(folder, seed, n, pressure, **options):
    """A jammed periodic packing, cached in ``folder`` (written atomically: safe for workers
    of one sweep that need the same packing at once)."""
    from .jamming import jammed
    from .packing import load_packing, save_packing

    key = json.dumps(dict(options, n=n, pressure=pressure, seed=seed), sort_keys=True)
    path = Path(folder) / (f"jammed-n{n}-P{pressure:g}-seed{seed}-"
                           f"{hashlib.sha1(key.encode()).hexdigest()[:10]}.h5")
    if path.exists():
        return load_packing(path)
    packing = jammed(n, pressure, seed=seed, **options)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f"{path.stem}.{os.getpid()}.partial.h5")
    partial.unlink(missing_ok=True)
    save_packing(packing, partial)
    os.replace(partial, path)
    return packing


def _packing(params, seed, folder):
    from .jamming import open_x
    from .lattices import hexagonal

    p = {k: v for k, v in params.items() if k in PACKING_KEYS[params["packing"]]}
    if params["packing"] == "hexagonal":
        return hexagonal(p.pop("nx"), p.pop("ny"), seed=seed, **p)
    return open_x(_jammed(folder, seed, **p), room=(30.0, 20.0))


def _threads(p):
    return p.get("threads", 1 if p["platform"] in ("CPU", "Reference") else None)


def _complete(path, packing, settings, threads):
    """The task's complete run file: reused, finished, resumed or run; (data, status).

    The run is written to ``<path>.partial.h5`` and renamed to ``path`` once complete,
    and only if its stored packing and ``settings`` (:func:`~openmm_granular.run.
    run_impulse` keywords) are the task's.
    """
    from openmm import OpenMMException

    from .run import checkpoint_path, complete_run, resume_run, run_impulse
    from .runfile import load_run

    partial = path.with_name(path.stem + ".partial.h5")
    data = complete_run(path, packing, **settings)
    if data is not None:
        return data, "reused"
    status = "ran"
    if complete_run(partial, packing, **settings) is not None:
        status = "finished"  # complete, but killed before its rename
    elif partial.exists() and checkpoint_path(partial).exists():
        try:
            resume_run(partial)
            if complete_run(partial, packing, **settings) is not None:
                status = "resumed"  # else a stale partial run of other parameters: rerun
        except (ValueError, OSError, KeyError, OpenMMException):
            pass
    if status == "ran":
        path.parent.mkdir(parents=True, exist_ok=True)
        run_impulse(packing, output=partial, overwrite=True, threads=threads, **settings)
    os.replace(partial, path)
    checkpoint_path(partial).unlink(missing_ok=True)
    return load_run(path), status


def run_task(params, seed, path):
    """One run of a sweep: reuse, resume or run it, and measure it; its summary row.

    Parameters
    ----------
    params : dict
        The task's parameters (``task``, the packing's, the run's), as :func:`tasks`
        gives them; defaults (:data:`DEFAULTS`) fill in keys left out.
    seed : int
        Seed of the packing (mass disorder or jamming).
    path : str or Path
        The run file (written as ``<path>.partial.h5``, renamed once complete); jammed
        packings are cached in ``packings/`` beside it.

    Returns
    -------
    dict
        ``params``, ``seed``, ``status`` ("reused", "ran", "resumed", "finished", or
        "failed" when the seed's packing cannot be made: a ``JammingError`` or
        ``PackingError``, named in ``note``; its numbers are NaN),
        ``path``, run health (``energy_drift``, and the largest δ/σ seen: ``max_overlap``
        in an impulse row, ``largest_overlap`` in a fluid row, where ``max_overlap`` is
        the parameter), the measured numbers of the task (module docstring; NaN where
        there is none: ``note`` says why) and ``seconds`` (wall clock).
    """
    from .jamming import JammingError
    from .packing import PackingError
    from .system import platform_name

    task = params.get("task", "impulse")
    p = dict(params)
    for key, value in DEFAULTS[task].items():
        p.setdefault(key, value)
    p["platform"] = platform_name(p["platform"])  # as the run file records it
    start = time.time()
    path = Path(path)
    try:
        row = (_fluid_task if task == "fluid" else _impulse_task)(p, seed, path)
    except (JammingError, PackingError) as error:
        # this seed's packing cannot be made (deterministic: a retry would fail again);
        # the other seeds go on, and the ensemble averages over those that ran
        row = dict(p, seed=seed, status="failed", path=str(path),  # no file there
                   note=f"{type(error).__name__}: {str(error).splitlines()[0]}")
        row.update({q: math.nan for q in QUANTITIES[task]})
    row.update(seconds=time.time() - start)
    return row


def _health(data):
    thermo = data["thermo"]
    return dict(energy_drift=float(np.max(np.abs(thermo["drift"]))),
                max_overlap=float(np.max(thermo["max_overlap"])))


def _impulse_task(p, seed, path):
    """An impulse run into an open packing; the amplitude decay of that run."""
    from .attenuation import analyse, profile_of_run
    from .fits import fit_exponential
    from .integrators import default_timestep
    from .lattices import grain_spacing

    packing = _packing(p, seed, path.parent / "packings")
    speed = float(p["impact_speed"])
    dt = float(default_timestep(speed, packing.masses))
    settings = dict(impact_speed=speed, dt=dt, steps=int(np.ceil(p["duration"] / dt)),
                    interval=int(p["interval"]), platform=p["platform"])
    data, status = _complete(path, packing, settings, _threads(p))
    row = dict(p, seed=seed, status=status, path=str(path), **_health(data),
               amplitude_rate=math.nan, amplitude_rate_error=math.nan, decay_model="",
               decay_crossover=math.nan, note="")
    for q in QUANTITIES["impulse"][1:]:
        row.update({q: math.nan, f"{q}_error": math.nan})
    prof = profile_of_run(data, spacing=grain_spacing(packing))
    use = prof.usable
    if use.sum() < 3:
        row["note"] = f"{int(use.sum())} usable bins: no decay fit"
        return row
    fit = fit_exponential(prof.distance[use], prof.amplitude[use])
    row.update(amplitude_rate=fit.value, amplitude_rate_error=fit.error)
    try:  # the regimes chosen automatically, as the decay studies do for a mean curve
        decay = analyse(prof.distance[use], prof.amplitude[use], prof.arrival[use])
    except ValueError as exc:
        row["note"] = f"no decay regimes: {exc}"
        return row
    row.update(decay_model=decay.regimes.model,
               decay_crossover=math.nan if decay.regimes.crossover is None
               else float(decay.regimes.crossover))
    for q, f in (("exponential_rate", decay.exponential), ("power_exponent", decay.power),
                 ("shock_time_exponent", decay.shock_time)):
        if f is not None:
            row.update({q: f.value, f"{q}_error": f.error})
    return row


def _fluid_task(p, seed, path):
    """A fluctuating-state run as the Fig. 3 study makes one; its pressure, c_L, z."""
    from .figure3 import (BIN_WIDTH, compressed_energy, impact_speed_for, injected_energy,
                          run_settings)
    from .impulse import Bins

    cache = path.parent / "packings"
    shape = {k: p[k] for k in ("aspect", "force_tolerance") if k in p}
    packing = _jammed(cache, seed, p["n"], p["pressure"], **shape)
    bins = Bins.covering(packing, BIN_WIDTH)  # as the Fig. 3 study's: bin 0 is hit
    e_pc = math.nan
    if "energy_factor" in p:
        # the compressed packing keeps the default force tolerance, as in the Fig. 3 study
        e_pc = compressed_energy(_jammed(cache, seed, p["n"], p["compressed_pressure"],
                                         **{k: v for k, v in shape.items() if k == "aspect"}))
        speed = impact_speed_for(packing, p["energy_factor"] * e_pc, bins)
    else:
        speed = float(p["impact_speed"])
    settings = run_settings(packing, speed, p)
    data, status = _complete(path, packing, settings, _threads(p))
    health = _health(data)  # max_overlap is a parameter here: the largest seen is renamed
    return dict(p, seed=seed, status=status, path=str(path), impact_speed=speed,
                injected_energy=injected_energy(packing, speed, bins), E_PC=e_pc,
                energy_drift=health["energy_drift"], largest_overlap=health["max_overlap"],
                dt=settings["dt"], steps=settings["steps"], **_fluid_numbers(data, p))


def _fluid_numbers(data, p):
    """The numbers of :func:`~openmm_granular.fluid.analyse` a row keeps (NaN: none)."""
    from .fluid import analyse

    nan = math.nan
    row = dict(t_start=nan, state_pressure=nan, state_pressure_error=nan,
               contact_pressure=nan, contact_pressure_error=nan, temperature=nan,
               temperature_error=nan, sound_speed=nan, sound_speed_error=nan,
               half_width_exponent=nan, half_width_exponent_error=nan,
               half_width_systematic=nan,
               transverse_propagating=nan, note="")
    try:
        result = analyse(data, segment=p.get("segment"), k_max=p.get("k_max"))
    except ValueError as exc:
        row["note"] = f"no fluctuating state: {exc}"
        return row
    long, notes = result["longitudinal"], []
    row.update(t_start=result["t_start"], state_pressure=float(result["pressure"][0]),
               state_pressure_error=float(result["pressure"][1]),
               contact_pressure=float(result["contact_pressure"][0]),
               contact_pressure_error=float(result["contact_pressure"][1]),
               temperature=float(result["temperature"][0]),
               temperature_error=float(result["temperature"][1]),
               transverse_propagating=int(np.sum(result["transverse"]["dispersion"]
                                                 .propagating)))
    if long["sound_speed"] is not None:
        row.update(sound_speed=float(long["sound_speed"][0]),
                   sound_speed_error=float(long["sound_speed"][1]))
    else:
        notes.append(f"no c_L: {long['no_sound']}")
    if long["half_width"] is not None:
        fit, comparison = long["half_width"]
        row.update(half_width_exponent=fit.value, half_width_exponent_error=fit.error,
                   half_width_systematic=comparison["systematic"])
    else:
        notes.append(f"no z: {long['no_half_width']}")
    row["note"] = "; ".join(notes)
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


def _ensemble(rows, varied, quantities):
    """Per combination of the varied keys: each quantity's mean over seeds, its standard
    error and the seeds that gave a value."""
    from .ensemble import mean_and_error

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


def scaling(rows, x, quantities, *, by=()):
    """Power-law exponents q ∝ x^a over the runs of each seed, averaged over seeds.

    Each seed's runs (with the same values of the ``by`` keys) give one weighted fit
    (:func:`~openmm_granular.fits.fit_power_law` in log q against log x, weighted by the
    rows' ``q_error`` where every point has one, else unweighted); the exponents are then
    averaged over seeds.  The error quoted is, as for every ensemble fit here
    (:func:`~openmm_granular.ensemble.combined_error`), the larger of the standard error
    over seeds (the packing-to-packing scatter, which a single fit cannot see) and the
    per-seed fit error divided by √(seeds) (what the fits' own errors allow).

    Parameters
    ----------
    rows : list of dict
        Sweep rows (:func:`sweep`'s return value, or ``index.csv`` read as numbers).
    x : str
        The column scaled against (a varied key, or ``injected_energy``; > 0).
    quantities : sequence of str
        Columns to scale (> 0 where used; non-finite values are left out).
    by : sequence of str
        Other varied keys: one result per combination of their values.

    Returns
    -------
    list of dict
        Per combination of ``by`` and quantity: the ``by`` values, ``x``, ``quantity``,
        ``exponent`` (mean over seeds), ``exponent_error`` (the error quoted, above),
        ``seed_error`` (the standard error over seeds; NaN with one seed), ``fit_error``
        (the mean of the per-seed fit errors), ``seeds`` (how many had at least three
        usable runs) and ``per_seed`` ("seed:a" pairs, ``;``-separated).  A combination
        where no seed has three usable runs is left out.
    """
    from .ensemble import combined_error, mean_and_error
    from .fits import fit_power_law, usable_errors

    groups = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in by), {}).setdefault(r["seed"], []).append(r)
    out = []
    for combo, seeds in groups.items():
        for q in quantities:
            fits = {}
            for seed, members in seeds.items():
                u = np.array([float(m.get(x, math.nan)) for m in members])
                v = np.array([float(m.get(q, math.nan)) for m in members])
                e = np.array([float(m.get(f"{q}_error", math.nan)) for m in members])
                ok = np.isfinite(u) & np.isfinite(v) & (u > 0) & (v > 0)
                if np.unique(u[ok]).size < 3:
                    continue
                fits[seed] = fit_power_law(u[ok], v[ok], growth=True,
                                           y_error=usable_errors(e[ok]))
            if not fits:
                continue
            mean, seed_error = mean_and_error([f.value for f in fits.values()])
            fit_error = float(np.mean([f.error for f in fits.values()]))
            error = combined_error(fit_error / math.sqrt(len(fits)), seed_error)
            numbers = (x, q, mean, error, seed_error, fit_error, len(fits),
                       ";".join(f"{s}:{f.value:.6g}" for s, f in fits.items()))
            out.append(dict(zip(by, combo), **dict(zip(SCALING_COLUMNS, numbers))))
    return out


#: Lines drawn beside the measured scalings: (x, quantity) -> (exponent, label).
REFERENCE_EXPONENTS = {
    ("injected_energy", "sound_speed"): (SOUND_ENERGY_EXPONENT, "E^{1/10} (paper)"),
    ("injected_energy", "contact_pressure"): (PRESSURE_ENERGY_EXPONENT,
                                              "E^{3/5} (E ~ P^{5/3}, scaling)"),
    ("injected_energy", "temperature"): (1.0, "E^1"),
    ("mass_disorder", "amplitude_rate"): (2.0, "ε² (collision model)"),
    ("mass_disorder", "exponential_rate"): (2.0, "ε² (collision model)"),
}


_UNITS = dict(injected_energy="K", state_pressure="K/σ²", contact_pressure="K/σ²",
              temperature="K per grain", sound_speed="σ/τ", impact_speed="σ/τ",
              amplitude_rate="1/grain", exponential_rate="1/grain")


def plot_scaling(rows, exponents, path):
    """One log-log panel per :func:`scaling` row: each seed's runs, its fit, the reference.

    Parameters
    ----------
    rows : list of dict
        The sweep rows the exponents were fitted to.
    exponents : list of dict
        :func:`scaling`'s rows.
    path : str or Path
        The PNG to write.

    Returns
    -------
    Path
    """
    from .figures import pyplot, save

    plt = pyplot()
    columns = min(3, len(exponents))
    lines = -(-len(exponents) // columns)
    fig, axes = plt.subplots(lines, columns, figsize=(4.6 * columns, 3.8 * lines),
                             squeeze=False)
    for ax in axes.flat[len(exponents):]:
        ax.set_visible(False)
    for ax, e in zip(axes.flat, exponents):
        at = {k: v for k, v in e.items() if k not in SCALING_COLUMNS}
        members = [r for r in rows if all(r[k] == v for k, v in at.items())]
        x, q = e["x"], e["quantity"]
        for i, seed in enumerate(dict.fromkeys(r["seed"] for r in members)):
            mine = [r for r in members if r["seed"] == seed]
            u = np.array([float(r.get(x, math.nan)) for r in mine])
            v = np.array([float(r.get(q, math.nan)) for r in mine])
            err = np.array([float(r.get(f"{q}_error", math.nan)) for r in mine])
            ax.errorbar(u, v, yerr=np.where(np.isfinite(err), err, 0), fmt="o-", ms=3,
                        lw=0.6, color=f"C{i % 10}", alpha=0.8, label=f"seed {seed}")
        u = np.array([float(r.get(x, math.nan)) for r in members])
        v = np.array([float(r.get(q, math.nan)) for r in members])
        ok = np.isfinite(u) & np.isfinite(v) & (u > 0) & (v > 0)
        grid = np.geomspace(u[ok].min(), u[ok].max(), 50)
        u0, v0 = np.exp(np.mean(np.log(u[ok]))), np.exp(np.mean(np.log(v[ok])))
        ax.plot(grid, v0 * (grid / u0) ** e["exponent"], "k--", zorder=3,
                label=f"mean a = {e['exponent']:.4g} ± {e['exponent_error']:.2g}")
        if (x, q) in REFERENCE_EXPONENTS:
            a, label = REFERENCE_EXPONENTS[(x, q)]
            ax.plot(grid, v0 * (grid / u0) ** a, "r-", lw=3, alpha=0.4, zorder=1, label=label)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(plt.NullFormatter())  # minor labels collide in x
        ax.set_xlabel(f"{x} ({_UNITS.get(x, '')})".replace(" ()", ""))
        ax.set_ylabel(f"{q} ({_UNITS.get(q, '')})".replace(" ()", ""))
        where = ", ".join(f"{k} = {v}" for k, v in at.items())
        ax.set_title(f"{q} ∝ {x}^a over {e['seeds']} seeds{f' ({where})' if where else ''}",
                     fontsize=8)
        ax.legend(fontsize=6, ncol=2)
    save(fig, path)
    return Path(path)


def _scalings(rows, vary, task):
    """:func:`scaling` against each varied key with three or more positive values."""
    keys = list(vary)
    out = []
    for key in keys:
        values = vary[key]
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0
                      for v in values)
        if not numeric or len(set(values)) < 3:
            continue
        x = "injected_energy" if task == "fluid" and key in _ENERGY_KEYS else key
        out += scaling(rows, x, SCALED[task], by=[k for k in keys if k != key])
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
                if row["status"] == "failed":
                    tqdm.write(f"sweep: seed {row['seed']} of {Path(row['path']).stem} failed "
                               f"({row['note']}); the others go on")
                bar.update(1)
    ordered = [rows[str(path)] for _, _, path in todo]
    _write_csv(Path(spec["out"]) / "index.csv", ordered)
    _write_csv(Path(spec["out"]) / "ensemble.csv", _ensemble(
        ordered, list(spec["vary"]), QUANTITIES[spec["base"]["task"]]))
    exponents = _scalings(ordered, spec["vary"], spec["base"]["task"])
    if exponents:
        _write_csv(Path(spec["out"]) / "scaling.csv", exponents)
        plot_scaling(ordered, exponents, Path(spec["out"]) / "scaling.png")
    else:  # no varied key with three values: no scaling (and none left from another spec)
        for name in ("scaling.csv", "scaling.png"):
            (Path(spec["out"]) / name).unlink(missing_ok=True)
    return ordered
