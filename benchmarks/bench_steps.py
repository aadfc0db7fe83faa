"""Time OpenMM steps for the hexagonal impulse, against the platform's no-force floor.

What it measures
----------------
For each system size N, three OpenMM contexts on the same platform, with the same N
particles and the same masses:

* ``Hertz verlet``: the hexagonal impulse (``hexagonal(nx, ny, orientation="layers",
  mass_disorder=0.1, seed=1)``, impact speed U_p = 0.01 on the leftmost bin, time step
  ``default_timestep(U_p, masses)``) built by :func:`openmm_granular.make_simulation`
  with ``integrator="verlet"`` (OpenMM's leapfrog ``VerletIntegrator``);
* ``Hertz velocity-verlet``: the same with ``integrator="velocity-verlet"``
  (:class:`openmm_granular.engine.law.integrators.VelocityVerletIntegrator`, a ``CustomIntegrator``);
* ``no-force``: an ``openmm.System`` with the same particles and masses and no force at
  all, stepped by a plain ``openmm.VerletIntegrator`` with the same dt, started from the
  same positions and velocities.  It is the platform's own per-step floor: integration,
  bookkeeping and call overhead, with no force evaluation.

Each context is warmed up by a few steps; then only ``integrator.step(steps)`` calls are
timed with :func:`time.perf_counter`.  The three contexts of one N are timed round robin,
``repeats`` times each, and the median is reported, as µs/step and steps/s.  The last
column, Hertz verlet / no-force, is how many "empty steps" one Hertz step costs.

The numbers are wall-clock times on whatever machine runs the script, with whatever else
it is running: compare them only within one run.

Reduced units throughout: lengths in σ (grain diameter), masses in m (mean grain mass),
energies in K (contact stiffness), time in τ = σ (m/K)^{1/2}; the benchmark's own output is
in wall-clock seconds.

Run
---
From the repository root, with the package installed::

    python benchmarks/bench_steps.py
    python benchmarks/bench_steps.py --sizes 4000 16000 --steps 300 --repeats 5 \\
        --threads 2 --json bench.json

Sizes are rounded to a ``layers`` lattice of nx × ny grains with nx ≈ 10 ny
(4000 → 200 × 20, 16000 → 400 × 40, 64000 → 800 × 80).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time

import numpy as np
import openmm

from openmm_granular.engine.model.impulse import impulse_velocities
from openmm_granular.engine.law.integrators import default_timestep
from openmm_granular.engine.model.lattices import hexagonal
from openmm_granular.engine.run.simulation import make_simulation
from openmm_granular.engine.reports.state import set_velocities
from openmm_granular.engine.law.system import get_platform

#: Impact speed U_p of the benchmark, in σ/τ.
IMPACT_SPEED = 0.01

#: Relative mass disorder ε of the benchmark packing.
MASS_DISORDER = 0.1

#: Steps taken by every context before it is timed.
WARMUP_STEPS = 20

#: Row keys, in table order.
CASES = ("hertz_verlet", "hertz_velocity_verlet", "no_force")


def lattice_shape(n):
    """Lattice size (nx, ny) with nx ≈ 10 ny and nx ny ≈ n.

    Parameters
    ----------
    n : int
        Requested number of grains.

    Returns
    -------
    tuple of int
        ``ny = round(sqrt(n / 10))`` (at least 3), ``nx = round(n / ny)`` (at least 2).
    """
    ny = max(3, int(round(math.sqrt(n / 10.0))))
    nx = max(2, int(round(n / ny)))
    return nx, ny


def _no_force_context(system, dt, positions, velocities, platform, properties):
    """A context with the particles and masses of ``system`` and no force at all."""
    bare = openmm.System()
    for k in range(system.getNumParticles()):
        bare.addParticle(system.getParticleMass(k))
    integrator = openmm.VerletIntegrator(float(dt))
    context = openmm.Context(bare, integrator, platform, properties)
    context.setPositions(positions)
    context.setVelocities(velocities)
    return context, integrator


def _threads_in_use(context):
    """The CPU platform's thread count for a context, or None on other platforms."""
    platform = context.getPlatform()
    if platform.getName() != "CPU":
        return None
    return int(platform.getPropertyValue(context, "Threads"))


def _time_steps(integrator, steps):
    t0 = time.perf_counter()
    integrator.step(steps)
    return time.perf_counter() - t0


def bench_size(n, *, steps, repeats, platform="CPU", threads=None):
    """Time the three contexts of one system size.

    Parameters
    ----------
    n : int
        Requested number of grains (rounded by :func:`lattice_shape`).
    steps : int
        Steps per timed call.
    repeats : int
        Timed calls per context; the median is kept.
    platform : str
        OpenMM platform name.
    threads : int, optional
        CPU threads; OpenMM's default when None.

    Returns
    -------
    dict
        ``n``, ``nx``, ``ny``, ``dt`` (τ), ``threads`` and, for each of :data:`CASES`,
        ``<case>_us_per_step`` and ``<case>_steps_per_s`` (medians) and
        ``<case>_samples_us_per_step`` (all repeats), plus ``ratio_hertz_verlet_no_force``.
    """
    nx, ny = lattice_shape(n)
    packing = hexagonal(nx, ny, orientation="layers", mass_disorder=MASS_DISORDER, seed=1)
    dt = default_timestep(IMPACT_SPEED, packing.masses)
    v0 = impulse_velocities(packing, IMPACT_SPEED)

    integrators = {}
    keep = []  # simulations and contexts must outlive the timing loop
    for case, name in (("hertz_verlet", "verlet"), ("hertz_velocity_verlet", "velocity-verlet")):
        sim = make_simulation(packing, dt=dt, platform=platform, threads=threads,
                              integrator=name)
        set_velocities(sim, v0)
        sim.step(WARMUP_STEPS)
        integrators[case] = sim.integrator
        keep.append(sim)
    hertz = keep[0]
    plat, properties = get_platform(platform, threads=threads)
    positions = np.column_stack([packing.positions, np.zeros(packing.n)])
    velocities = np.column_stack([v0, np.zeros(packing.n)])
    context, integrator = _no_force_context(hertz.system, dt, positions, velocities,
                                            plat, properties)
    integrator.step(WARMUP_STEPS)
    integrators["no_force"] = integrator
    keep.append(context)

    samples = {case: [] for case in CASES}
    for _ in range(repeats):
        for case in CASES:  # round robin: a load spike on a shared machine hits all three
            samples[case].append(_time_steps(integrators[case], steps) / steps * 1e6)

    for sim in keep[:2]:
        x = sim.context.getState(getPositions=True).getPositions(asNumpy=True)._value
        if not np.all(np.isfinite(x)):
            raise RuntimeError(f"N={packing.n}: the Hertz run blew up (non-finite positions)")

    row = dict(n=int(packing.n), nx=nx, ny=ny, dt=float(dt),
               threads=_threads_in_use(hertz.context))
    for case in CASES:
        us = statistics.median(samples[case])
        row[f"{case}_us_per_step"] = us
        row[f"{case}_steps_per_s"] = 1e6 / us
        row[f"{case}_samples_us_per_step"] = samples[case]
    row["ratio_hertz_verlet_no_force"] = (row["hertz_verlet_us_per_step"]
                                          / row["no_force_us_per_step"])
    return row


def markdown_table(rows):
    """The benchmark rows as a Markdown table (µs/step medians, then steps/s).

    Parameters
    ----------
    rows : list of dict
        As returned by :func:`bench_size`.

    Returns
    -------
    str
    """
    lines = [
        "| N | Hertz verlet µs/step | Hertz velocity-verlet µs/step | no-force µs/step "
        "| ratio hertz-verlet / no-force | Hertz verlet steps/s "
        "| Hertz velocity-verlet steps/s | no-force steps/s |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['n']} ({r['nx']}×{r['ny']}) "
            f"| {r['hertz_verlet_us_per_step']:.1f} "
            f"| {r['hertz_velocity_verlet_us_per_step']:.1f} "
            f"| {r['no_force_us_per_step']:.1f} "
            f"| {r['ratio_hertz_verlet_no_force']:.1f} "
            f"| {r['hertz_verlet_steps_per_s']:.0f} "
            f"| {r['hertz_velocity_verlet_steps_per_s']:.0f} "
            f"| {r['no_force_steps_per_s']:.0f} |"
        )
    return "\n".join(lines)


def parse_args(argv=None):
    """Command-line options (see ``--help``)."""
    parser = argparse.ArgumentParser(
        description="Steps per second of the hexagonal Hertz impulse (verlet and "
                    "velocity-verlet) against a no-force System on the same platform.")
    parser.add_argument("--sizes", type=int, nargs="+", default=[4000, 16000, 64000],
                        help="numbers of grains N (default: 4000 16000 64000)")
    parser.add_argument("--steps", type=int, default=500,
                        help="steps per timed call (default: 500)")
    parser.add_argument("--repeats", type=int, default=3,
                        help="timed calls per context; the median is reported (default: 3)")
    parser.add_argument("--platform", default="CPU", help="OpenMM platform (default: CPU)")
    parser.add_argument("--threads", type=int, default=None,
                        help="CPU threads (default: OpenMM's default)")
    parser.add_argument("--json", metavar="PATH", default=None,
                        help="also write the results as JSON to PATH")
    args = parser.parse_args(argv)
    for name in ("steps", "repeats"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be >= 1")
    if any(n < 6 for n in args.sizes):
        parser.error("--sizes must be >= 6 grains each")
    return args


def main(argv=None):
    """Run the benchmark, print the table, optionally write JSON."""
    args = parse_args(argv)
    rows = []
    for n in args.sizes:
        t0 = time.perf_counter()
        rows.append(bench_size(n, steps=args.steps, repeats=args.repeats,
                               platform=args.platform, threads=args.threads))
        print(f"# N={rows[-1]['n']} done in {time.perf_counter() - t0:.1f} s",
              file=sys.stderr, flush=True)
    threads = rows[0]["threads"] if rows else args.threads
    header = {
        "platform": args.platform,
        "threads": threads if threads is not None else "n/a",
        "threads_requested": args.threads if args.threads is not None else "OpenMM default",
        "openmm_version": openmm.__version__,
        "steps": args.steps,
        "repeats": args.repeats,
        "warmup_steps": WARMUP_STEPS,
        "impact_speed": IMPACT_SPEED,
        "mass_disorder": MASS_DISORDER,
    }
    print(f"Platform: {header['platform']}; threads: {header['threads']} "
          f"(requested: {header['threads_requested']}); OpenMM {header['openmm_version']}; "
          f"{args.steps} steps × {args.repeats} repeats (median), "
          f"{WARMUP_STEPS} warm-up steps.")
    print()
    print(markdown_table(rows))
    print()
    print("Note: wall-clock times on this machine under its current load; the numbers are "
          "only comparable within one run.")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({**header, "rows": rows}, fh, indent=2)
            fh.write("\n")
    return rows


if __name__ == "__main__":
    main()
