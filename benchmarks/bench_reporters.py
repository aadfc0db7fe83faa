"""Time the streaming reporters of the hexagonal impulse against the bare OpenMM steps.

What it measures
----------------
For each system size N, the hexagonal impulse (``hexagonal(nx, ny, orientation="layers",
mass_disorder=0.1, seed=1)``, impact speed U_p = 0.01 on the leftmost bin through
:func:`openmm_granular.impulse_velocities` and :func:`openmm_granular.set_velocities`, time
step ``default_timestep(U_p, masses)``, ``make_simulation``'s integrator, ``--integrator``:
leapfrog by default, as in the protocols) is built as one ``openmm.app.Simulation`` per
configuration, all from the same packing, on the same platform with the same threads:

* ``none``: no reporters, ``simulation.step(steps)`` (case (a));
* ``all``: the streaming reporters at the intervals of ``--protocol`` (case (b)):
  ``fig2`` (the Fig. 2 protocols: bins and thermo every 50 steps, no currents), ``fig3``
  (the Fig. 3 protocols: bins and thermo every 200 steps, currents every 20 with n_max =
  24) or ``mixed`` (bins and thermo every 100, currents every 20 with n_max = 64, the
  default of earlier versions); :class:`~openmm_granular.engine.reports.reporters.BinnedVelocityReporter`
  on ``Bins.covering(packing)``, :class:`~openmm_granular.engine.reports.reporters.ThermoReporter`,
  :class:`~openmm_granular.engine.reports.reporters.CurrentDensityReporter` with ``length =
  packing.box[0]``, writing into a real :class:`~openmm_granular.engine.runfile.writer.RunWriter`
  in a temporary folder (default ``flush_seconds``), each with ``run_impulse``'s ``block``
  (the rows taken inside the integrator's steps where the host read applies, written once
  a block: ``--steps`` must be a multiple of the blocks; versions before `d178cf8` block
  the currents alone);
* ``each``: the same, with each row reported at its step (no block: the path of the
  package before the blocks, and of a reporter made without one) (case (b*));
* ``state``: the same reporters through an OpenMM State (``engine.native_reads.ENABLED =
  False``: the State's vectors, the compiled sums), the path of the package before the
  host read, and the path wherever the host read does not apply (case (b''));
* ``numpy``: the same reporters on the numpy path (through a State,
  ``engine.compiled_sums.COMPILED = False``
  while its calls run): what the compiled sums save, side by side (case (b'));
* ``bins``, ``thermo``, ``currents``: each reporter alone, at the same interval, into its
  own RunWriter (case (c); ``--no-alone`` skips them).

Every configuration is warmed up by :data:`WARMUP_STEPS` steps (one full cycle of every
reporter: first HDF5 chunks, first contact search, compiled loops loaded); then only
``simulation.step(steps)`` calls are timed with :func:`time.perf_counter`.  The
configurations of one N are timed in ``repeats`` rounds of one call each (in a new random
order every round, seeded), so that all of them cover the same stretch of simulated time
and a load spike on a shared machine hits all of them.  The run files' writers flush at
``FLUSH_SECONDS`` × (number of configurations): each configuration steps in one call of
that many, so its flushes come as often per step as in a run of its own (with the
default, a writer's clock running through the other configurations' calls flushed several
times as often).  Reported is the lower decile of each configuration's timed calls
(``--statistic low``, default) or their median (``--statistic median``), in µs/step: on
a shared virtual machine other tenants only ever add time (steal time swings a call by
±30 %), so the low quantile of many short calls estimates the undisturbed cost, and two
runs agree to a few per cent where their medians did not.  The overhead of a
configuration is ``t(config) / t(none) - 1``, with a 90 % bootstrap interval (the rounds
resampled, each keeping its calls side by side: :func:`overhead_interval`), and beside
it the paired overhead: the median over the rounds of each round's call against the bare
call of the same round (:func:`paired_overhead`), which compares calls that shared a
stretch of the machine's load.  "ms/report" charges that extra time to the
configuration's report events (``getState`` calls: the reporters due at one step share
one State, its synchronous read and its contact sums); it is the cost of one report
including its ``getState`` (for leapfrog, whose velocities need the forces, one force
evaluation, which the plugin's integrator reuses for the step after it).

Note that the reporters alone do not add up to ``all``: alone, ``bins`` and ``thermo``
each pay their own ``getState``, State conversion and contact search.  An overhead
smaller than the spread of the timed calls (the min–max column) is noise, and so is a
negative one.

The numbers are wall-clock times on whatever machine runs the script, with whatever else
it is running: compare them only within one run.  The load average before and after the
run is printed with the table.

Reduced units throughout: lengths in σ (grain diameter), masses in m (mean grain mass),
energies in K (contact stiffness), time in τ = σ (m/K)^{1/2}; the benchmark's own output is
in wall-clock time.

Run
---
From the repository root, with the package installed::

    python benchmarks/bench_reporters.py
    python benchmarks/bench_reporters.py --protocol fig3 --steps 1000 --repeats 30 \\
        --platform Reference --threads 1 --json reporters.json
    python benchmarks/bench_reporters.py --sizes 4000 64000 --large-steps 500 --no-alone \\
        --threads 2
    python benchmarks/bench_reporters.py --table reporters.json   # the table again

``--steps`` (and ``--large-steps``, used for N >= ``--large-n``) must be multiples of the
longest report interval, so that every timed call holds the same number of reports.  Sizes are rounded to a
``layers`` lattice of nx × ny grains with nx ≈ 10 ny (4000 → 200 × 20,
64000 → 800 × 80).
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import openmm

try:
    from openmm_granular.engine.reports import compiled_sums
except ImportError:  # a version before the compiled sums: no numpy case to compare
    compiled_sums = None
try:
    from openmm_granular.engine.reports import native_reads
except ImportError:  # a version before the host read: no State case to compare
    native_reads = None
from openmm_granular.engine.model.impulse import Bins, impulse_velocities
from openmm_granular.engine.law.integrators import default_timestep
from openmm_granular.engine.model.lattices import hexagonal
from openmm_granular.engine.reports.reporters import (BinnedVelocityReporter, CurrentDensityReporter,
                                       ThermoReporter)
from openmm_granular.engine.runfile.reader import FLUSH_SECONDS, load_run
from openmm_granular.engine.runfile.writer import RunWriter
from openmm_granular.engine.run.simulation import make_simulation
from openmm_granular.engine.reports.state import set_velocities

try:  # the blocks of rows taken inside the steps, as run_impulse sets them
    from openmm_granular.engine.reports.reporters import drain
    from openmm_granular.engine.run.impulse_run import PROGRESS_STEPS
except ImportError:  # a version before them: every case reports each row at its step
    drain = PROGRESS_STEPS = None

#: The reporters that take a ``block`` in this version of the package (the currents
#: alone before `d178cf8`).
TAKE_BLOCKS = ({"bins", "thermo", "currents"}
               if "block" in inspect.signature(ThermoReporter).parameters else {"currents"})

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_steps import _threads_in_use, lattice_shape  # noqa: E402  (shared helpers)

#: Impact speed U_p of the benchmark, in σ/τ.
IMPACT_SPEED = 0.01

#: Relative mass disorder ε of the benchmark packing.
MASS_DISORDER = 0.1

#: Report intervals (steps) and number of wavenumbers of each ``--protocol``: ``fig2``
#: and ``fig3`` are the paper protocols' own (``paper/config/fig2a.toml``: bins and thermo
#: every 50 steps, no currents; ``fig3.toml``: bins and thermo every 200, currents every 20,
#: n_max = 24), ``mixed`` the earlier default of this benchmark.
PROTOCOLS = {"mixed": ({"bins": 100, "thermo": 100, "currents": 20}, 64),
             "fig2": ({"bins": 50, "thermo": 50}, 0),
             "fig3": ({"bins": 200, "thermo": 200, "currents": 20}, 24)}

#: Report intervals of the protocol benchmarked, in steps (set by :func:`use_protocol`).
INTERVALS = dict(PROTOCOLS["mixed"][0])

#: Number of wavenumbers of the current densities, k_n = 2π n / L_x, n = 1 … N_MAX.
N_MAX = PROTOCOLS["mixed"][1]

#: The integrator of every configuration (``--integrator``; ``make_simulation``'s names).
INTEGRATOR = "verlet"

#: Steps taken by every configuration before it is timed (a multiple of every interval).
WARMUP_STEPS = 200

#: Longest report interval: timed calls are multiples of it.
PERIOD = max(INTERVALS.values())

#: Steps between the writes of each reporter whose rows the integrator takes in its steps
#: (``run_impulse``'s blocks; set by :func:`use_protocol`; empty in a version of the
#: package without them).
BLOCKS = {}

#: Row keys, in table order: no reporters, all of them (host read where it applies, compiled
#: sums, the rows taken in the steps and written a block at a time, as ``run_impulse``
#: runs them), the same with each row reported at its step (no block), all of them
#: through a State (``native_reads.ENABLED = False``), all of them on the numpy path
#: (``compiled_sums.COMPILED = False``, through a State), then each alone.
CASES = ("none", "all", "each", "state", "numpy", "bins", "thermo", "currents")

#: Reporters of each configuration.
REPORTERS = {"none": (), "all": ("bins", "thermo", "currents"),
             "each": ("bins", "thermo", "currents"),
             "state": ("bins", "thermo", "currents"),
             "numpy": ("bins", "thermo", "currents"), "bins": ("bins",),
             "thermo": ("thermo",), "currents": ("currents",)}

#: Configurations whose rows go in blocks (where the host read applies).
BLOCKED = ("all", "bins", "thermo", "currents")


def use_protocol(name):
    """Benchmark the report intervals and n_max of one of :data:`PROTOCOLS`."""
    global INTERVALS, N_MAX, PERIOD, CASES, BLOCKS
    intervals, N_MAX = PROTOCOLS[name]
    INTERVALS = dict(intervals)
    BLOCKS = {r: every * -(-PROGRESS_STEPS // every) for r, every in INTERVALS.items()
              if PROGRESS_STEPS and r in TAKE_BLOCKS}
    PERIOD = max([*INTERVALS.values(), *BLOCKS.values()])
    for case in ("all", "each", "state", "numpy"):
        REPORTERS[case] = tuple(r for r in ("bins", "thermo", "currents") if r in INTERVALS)
    CASES = tuple(c for c in ("none", "all", "each", "state", "numpy", "bins", "thermo",
                              "currents")
                  if all(r in INTERVALS for r in REPORTERS[c]) and (c != "each" or BLOCKS))


def _n_max(packing):
    """:data:`N_MAX`, or fewer for a box too short for it (k_n ≤ π/σ, the bins' Nyquist)."""
    return min(N_MAX, int(np.floor(packing.box[0] / 2.0)))


def _make_reporter(name, writer, packing, bins, blocked):
    block = dict(block=BLOCKS[name]) if blocked and name in BLOCKS else {}
    if name == "bins":
        return BinnedVelocityReporter(writer, INTERVALS["bins"], bins, **block)
    if name == "thermo":
        return ThermoReporter(writer, INTERVALS["thermo"], packing, **block)
    if name == "currents":
        return CurrentDensityReporter(writer, INTERVALS["currents"], packing.box[0],
                                      _n_max(packing), **block)
    raise ValueError(f"unknown reporter {name!r}")


def _report_events(case, start, stop):
    """Number of ``getState`` calls OpenMM makes for a configuration in (start, stop]."""
    due = set()
    for name in REPORTERS[case]:
        interval = INTERVALS[name]
        if case in BLOCKED and name in BLOCKS:
            interval = BLOCKS[name]
        due.update(range((start // interval + 1) * interval, stop + 1, interval))
    return len(due)


class _Case:
    """One configuration: its Simulation, its reporters and its RunWriter (if any)."""

    def __init__(self, name, packing, v0, dt, bins, folder, platform, threads, flush_seconds):
        self.name = name
        self.names = REPORTERS[name]
        self.simulation = make_simulation(packing, dt=dt, platform=platform, threads=threads,
                                          integrator=INTEGRATOR)
        set_velocities(self.simulation, v0)
        self.writer = None
        self.path = None
        if self.names:
            self.path = Path(folder) / f"N{packing.n}-{name}.h5"
            self.writer = RunWriter(self.path, packing, flush_seconds=flush_seconds)
            reporters = [_make_reporter(r, self.writer, packing, bins, name in BLOCKED)
                         for r in self.names]
            for reporter in reporters:
                reporter.declare()
            self.writer.start()
            self.simulation.reporters.extend(reporters)
        self.samples = []  # µs/step of each timed call
        self.events = []  # getState calls in each timed call

    def time_steps(self, steps):
        start = self.simulation.currentStep
        _paths(self.name)
        t0 = time.perf_counter()
        self.simulation.step(steps)
        seconds = time.perf_counter() - t0
        _paths("all")
        self.samples.append(seconds / steps * 1e6)
        self.events.append(_report_events(self.name, start, self.simulation.currentStep))

    def finish(self):
        """Check the run stayed finite, close the file and check its row counts."""
        sim = self.simulation
        x = sim.context.getState(getPositions=True).getPositions(asNumpy=True)._value
        if not np.all(np.isfinite(x)):
            raise RuntimeError(f"{self.name}: the run blew up (non-finite positions)")
        if self.writer is None:
            return
        if drain is not None:
            drain(sim)
        self.writer.close()
        run = load_run(self.path)
        for name in self.names:
            expected = sim.currentStep // INTERVALS[name]
            got = len(run[name]["step"])
            if got != expected:
                raise RuntimeError(f"{self.name}: stream {name} has {got} rows, "
                                   f"expected {expected}")


def _paths(case):
    """Set the report paths of a configuration: the host read off for ``state`` and
    ``numpy``, the compiled sums off for ``numpy``."""
    if compiled_sums is not None:
        compiled_sums.COMPILED = case != "numpy"
    if native_reads is not None:
        native_reads.ENABLED = case not in ("state", "numpy")


#: How the timed calls of a configuration are summarised (``--statistic``).
STATISTICS = {"low": lambda samples: float(np.quantile(samples, 0.1)),
              "median": statistics.median}

#: Resamples of the rounds behind an overhead's confidence interval, and its level.
BOOTSTRAP, CONFIDENCE = 2000, 0.90


def _bootstrap(rounds, estimate, seed):
    """The (lower, upper) quantiles of level :data:`CONFIDENCE`, in per cent, of
    ``estimate(picks)`` (a fraction) over :data:`BOOTSTRAP` resamples of the rounds."""
    picks = np.random.default_rng(seed).integers(0, rounds, size=(BOOTSTRAP, rounds))
    tail = (1.0 - CONFIDENCE) / 2.0
    lower, upper = np.quantile([estimate(i) for i in picks], [tail, 1.0 - tail]) * 100.0
    return float(lower), float(upper)


def overhead_interval(samples, base, statistic="low", seed=0):
    """Bootstrap confidence interval of an overhead ``stat(samples) / stat(base) - 1``, in
    per cent: the rounds (one call of every configuration each, so ``samples[i]`` and
    ``base[i]`` were timed side by side) are resampled with replacement
    :data:`BOOTSTRAP` times; returns the (lower, upper) quantiles of level
    :data:`CONFIDENCE`."""
    samples, base = np.asarray(samples), np.asarray(base)
    stat = STATISTICS[statistic]
    return _bootstrap(len(base), lambda i: stat(samples[i]) / stat(base[i]) - 1.0, seed)


def paired_overhead(samples, base, seed=0):
    """The median over the rounds of ``samples[i] / base[i] - 1`` (each round's call of a
    configuration against the bare call timed beside it), in per cent, with its bootstrap
    interval (the rounds resampled as in :func:`overhead_interval`): (median, lower,
    upper).  It compares calls that shared a stretch of the machine's load, where the
    lower deciles of :func:`overhead_interval` compare each configuration's quietest calls,
    which other rounds may have given."""
    ratios = np.asarray(samples) / np.asarray(base) - 1.0
    lower, upper = _bootstrap(len(ratios), lambda i: np.median(ratios[i]), seed)
    return float(np.median(ratios) * 100.0), lower, upper


def problem(n):
    """The benchmark's problem at about ``n`` grains: (nx, ny, packing, dt, bins, v0), the
    lattice's shape, the packing, the step (τ), the bins and the impulse's velocities (σ/τ;
    reduced units)."""
    nx, ny = lattice_shape(n)
    packing = hexagonal(nx, ny, orientation="layers", mass_disorder=MASS_DISORDER, seed=1)
    bins = Bins.covering(packing)
    return (nx, ny, packing, default_timestep(IMPACT_SPEED, packing.masses), bins,
            impulse_velocities(packing, IMPACT_SPEED, bins=bins))


def bench_size(n, *, steps, repeats, folder, platform="CPU", threads=None, alone=True,
               statistic="low"):
    """Time the reporter configurations of one system size.

    Parameters
    ----------
    n : int
        Requested number of grains (rounded by :func:`lattice_shape`).
    steps : int
        Steps per timed call (a multiple of :data:`PERIOD`).
    repeats : int
        Timed calls per configuration; the median is kept.
    folder : str or Path
        Where the run files are written.
    platform : str
        OpenMM platform name.
    threads : int, optional
        CPU threads; OpenMM's default when None.
    alone : bool
        Also time each reporter alone.
    statistic : {"low", "median"}
        The lower decile or the median of the timed calls (:data:`STATISTICS`).

    Returns
    -------
    dict
        ``n``, ``nx``, ``ny``, ``dt`` (τ), ``steps``, ``threads``, ``bin_count``,
        ``n_max`` (:data:`N_MAX`, less only for boxes shorter than 2 N_MAX σ) and, for
        each configuration timed, ``<case>_us_per_step`` (``statistic``),
        ``<case>_samples_us_per_step``, ``<case>_reports_per_call`` (``getState`` calls),
        and for all but ``none`` ``<case>_overhead_percent``,
        ``<case>_overhead_interval_percent`` (lower, upper), ``<case>_paired_overhead_percent``
        (median, lower, upper) and ``<case>_ms_per_report``.
    """
    nx, ny, packing, dt, bins, v0 = problem(n)
    names = [c for c in CASES if (alone or c not in ("bins", "thermo", "currents"))
             and (c != "numpy" or compiled_sums)]
    if native_reads is None:
        names = [c for c in names if c != "state"]
    # A case steps one call in len(names) of the rounds, so its writer's wall clock runs
    # len(names) times as fast as its own stepping: its flushes are spaced to match, as
    # often per step as in a run of its own.
    flush_seconds = FLUSH_SECONDS * len(names)
    cases = [_Case(c, packing, v0, dt, bins, folder, platform, threads, flush_seconds)
             for c in names]
    for case in cases:
        _paths(case.name)
        case.simulation.step(WARMUP_STEPS)
        _paths("all")
    order = np.random.default_rng(n)
    for _ in range(repeats):  # rounds: same simulated stretch, same load spikes; in a new
        for i in order.permutation(len(cases)):  # order each round, so none always
            cases[i].time_steps(steps)           # follows the same neighbour
    for case in cases:
        case.finish()

    row = dict(n=int(packing.n), nx=nx, ny=ny, dt=float(dt), steps=steps,
               threads=_threads_in_use(cases[0].simulation.context),
               bin_count=int(bins.count), n_max=_n_max(packing))
    for case in cases:
        us = STATISTICS[statistic](case.samples)
        row[f"{case.name}_us_per_step"] = us
        row[f"{case.name}_samples_us_per_step"] = case.samples
        row[f"{case.name}_reports_per_call"] = case.events[0]
    base = row["none_us_per_step"]
    for case in cases[1:]:
        us = row[f"{case.name}_us_per_step"]
        row[f"{case.name}_overhead_percent"] = (us / base - 1.0) * 100.0
        row[f"{case.name}_overhead_interval_percent"] = overhead_interval(
            case.samples, cases[0].samples, statistic)
        row[f"{case.name}_paired_overhead_percent"] = paired_overhead(
            case.samples, cases[0].samples)
        row[f"{case.name}_ms_per_report"] = ((us - base) * steps / case.events[0] / 1e3)
    row["cases"] = list(names)
    return row


_LABELS = {"none": "(a) no reporters",
           "all": "(b) all reporters" + (" (compiled sums)" if compiled_sums else ""),
           "each": "(b*) all reporters, each currents row reported at its step",
           "state": "(b'') all reporters through a State (compiled sums)",
           "numpy": "(b') all reporters, numpy path",
           "bins": "(c) bins alone", "thermo": "(c) thermo alone",
           "currents": "(c) currents alone"}


def markdown_table(rows):
    """The benchmark rows as a Markdown table, one line per (N, configuration).

    Parameters
    ----------
    rows : list of dict
        As returned by :func:`bench_size`.

    Returns
    -------
    str
    """
    lines = ["| N | steps/call | configuration | µs/step | min–max µs/step "
             "| overhead vs (a) (90 % interval) | paired median (90 % interval) "
             "| getState calls/call | ms/report |",
             "|---:|---:|:---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        for case in r["cases"]:
            samples = r[f"{case}_samples_us_per_step"]
            overhead = ("—" if case == "none"
                        else f"{r[f'{case}_overhead_percent']:+.1f} % "
                             "({:+.1f} … {:+.1f})".format(
                                 *r[f"{case}_overhead_interval_percent"]))
            paired = r.get(f"{case}_paired_overhead_percent")
            paired = "—" if paired is None else "{:+.1f} % ({:+.1f} … {:+.1f})".format(*paired)
            per_report = "—" if case == "none" else f"{r[f'{case}_ms_per_report']:.2f}"
            lines.append(
                f"| {r['n']} ({r['nx']}×{r['ny']}) | {r['steps']} | {_LABELS[case]} "
                f"| {r[f'{case}_us_per_step']:.1f} "
                f"| {min(samples):.1f}–{max(samples):.1f} | {overhead} | {paired} "
                f"| {r[f'{case}_reports_per_call']} | {per_report} |")
    return "\n".join(lines)


def parse_args(argv=None):
    """Command-line options (see ``--help``)."""
    parser = argparse.ArgumentParser(
        description="Cost of the streaming reporters (bins, thermo, currents into a run "
                    "file) of the hexagonal impulse, against bare simulation.step().")
    parser.add_argument("--sizes", type=int, nargs="+", default=[4000, 64000],
                        help="numbers of grains N (default: 4000 64000)")
    parser.add_argument("--steps", type=int, default=2000,
                        help="steps per timed call, a multiple of the longest report interval "
                             "(default: 2000)")
    parser.add_argument("--large-steps", type=int, default=None,
                        help="steps per timed call for N >= --large-n (default: --steps)")
    parser.add_argument("--large-n", type=int, default=20000,
                        help="size from which --large-steps applies (default: 20000)")
    parser.add_argument("--repeats", type=int, default=15,
                        help="timed calls per configuration (default: 15)")
    parser.add_argument("--statistic", choices=sorted(STATISTICS), default="low",
                        help="summary of the timed calls: their lower decile (low, "
                             "default) or their median")
    parser.add_argument("--protocol", choices=sorted(PROTOCOLS), default="mixed",
                        help="report intervals and n_max: the Fig. 2 or Fig. 3 protocols' "
                             "own, or mixed (bins and thermo every 100, currents every 20, "
                             "n_max 64; default)")
    parser.add_argument("--integrator", choices=("verlet", "velocity-verlet"),
                        default="verlet", help="make_simulation's integrator (default: "
                        "verlet, the protocols')")
    parser.add_argument("--no-alone", dest="alone", action="store_false",
                        help="skip timing each reporter alone (case (c))")
    parser.add_argument("--platform", default="CPU", help="OpenMM platform (default: CPU)")
    parser.add_argument("--threads", type=int, default=None,
                        help="CPU threads (default: OpenMM's default)")
    parser.add_argument("--tmpdir", default=None,
                        help="parent folder of the temporary run files (default: the "
                             "system's temporary folder)")
    parser.add_argument("--json", metavar="PATH", default=None,
                        help="also write the results as JSON to PATH")
    parser.add_argument("--table", metavar="PATH", default=None,
                        help="time nothing: print the table of the JSON of an earlier run "
                             "(the intervals computed from its samples where it lacks "
                             "them)")
    args = parser.parse_args(argv)
    use_protocol(args.protocol)
    global INTEGRATOR
    INTEGRATOR = args.integrator
    if args.large_steps is None:
        args.large_steps = args.steps
    for name in ("steps", "large_steps"):
        value = getattr(args, name)
        if value < PERIOD or value % PERIOD:
            parser.error(f"--{name.replace('_', '-')} must be a positive multiple of "
                         f"{PERIOD} (the longest report interval or block)")
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    if any(n < 6 for n in args.sizes):
        parser.error("--sizes must be >= 6 grains each")
    return args


def table_of(path):
    """The Markdown table of an earlier run's JSON (``--json``), with the overheads'
    intervals (:func:`overhead_interval`, :func:`paired_overhead`) computed from its
    samples where the run that wrote it did not store them."""
    with open(path, encoding="utf-8") as fh:
        run = json.load(fh)
    for r in run["rows"]:
        base = r["none_samples_us_per_step"]
        for case in r["cases"][1:]:
            samples = r[f"{case}_samples_us_per_step"]
            r.setdefault(f"{case}_overhead_interval_percent",
                         overhead_interval(samples, base, run.get("statistic", "low")))
            r.setdefault(f"{case}_paired_overhead_percent", paired_overhead(samples, base))
    return markdown_table(run["rows"])


def main(argv=None):
    """Run the benchmark, print the table, optionally write JSON."""
    args = parse_args(argv)
    if args.table:
        print(table_of(args.table))
        return None
    load_before = os.getloadavg()
    rows = []
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench_reporters-", dir=args.tmpdir) as folder:
        for n in args.sizes:
            t0 = time.perf_counter()
            steps = args.large_steps if n >= args.large_n else args.steps
            rows.append(bench_size(n, steps=steps, repeats=args.repeats, folder=folder,
                                   platform=args.platform, threads=args.threads,
                                   alone=args.alone, statistic=args.statistic))
            print(f"# N={rows[-1]['n']} done in {time.perf_counter() - t0:.1f} s",
                  file=sys.stderr, flush=True)
    load_after = os.getloadavg()
    threads = rows[0]["threads"] if rows else args.threads
    header = {
        "platform": args.platform,
        "threads": threads if threads is not None else "n/a",
        "threads_requested": args.threads if args.threads is not None else "OpenMM default",
        "cpu_count": os.cpu_count(),
        "openmm_version": openmm.__version__,
        "repeats": args.repeats,
        "statistic": args.statistic,
        "warmup_steps": WARMUP_STEPS,
        "impact_speed": IMPACT_SPEED,
        "mass_disorder": MASS_DISORDER,
        "protocol": args.protocol,
        "integrator": args.integrator,
        "intervals": INTERVALS,
        "n_max": N_MAX,
        "load_average_before": list(load_before),
        "load_average_after": list(load_after),
        "wall_seconds": time.perf_counter() - t_all,
    }
    print(f"Platform: {header['platform']}; threads: {header['threads']} "
          f"(requested: {header['threads_requested']}; {header['cpu_count']} CPUs); "
          f"OpenMM {header['openmm_version']}; "
          f"{'lower decile' if args.statistic == 'low' else 'median'} of {args.repeats} "
          f"timed calls, "
          f"{WARMUP_STEPS} warm-up steps; integrator {args.integrator}; protocol "
          f"{args.protocol}: "
          + ", ".join(f"{r} every {i}" for r, i in INTERVALS.items())
          + f" steps{f' (n_max = {N_MAX})' if 'currents' in INTERVALS else ''}, into "
          f"RunWriter files.")
    print()
    print(markdown_table(rows))
    print()
    for r in rows:
        if "all_overhead_percent" in r:
            target = " (design target: ≤ 10 %)"
            lower, upper = r["all_overhead_interval_percent"]
            paired, low, high = r["all_paired_overhead_percent"]
            print(f"Overhead (b)/(a) - 1 at N = {r['n']}: {r['all_overhead_percent']:.1f} % "
                  f"({CONFIDENCE:.0%} interval {lower:+.1f} … {upper:+.1f} %); paired "
                  f"median {paired:+.1f} % ({low:+.1f} … {high:+.1f} %){target}")
    print()
    print(f"Note: wall-clock times on a shared machine under its current load (load "
          f"average {load_before[0]:.2f} before, {load_after[0]:.2f} after; "
          f"{header['wall_seconds']:.0f} s in all); the numbers are only comparable "
          f"within one run.")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({**header, "rows": rows}, fh, indent=2)
            fh.write("\n")
    return rows


if __name__ == "__main__":
    main()
