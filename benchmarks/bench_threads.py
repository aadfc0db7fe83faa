"""The plugin's step on one and two threads, side by side with a hand-written numba step.

What it measures
----------------
The peers' problem: a Hertz lattice ``hexagonal(nx, ny, orientation="layers",
mass_disorder=0.1, seed=1)`` (masses 1 + 0.1 ξ), an impulse U_p on its leftmost bin
(``--speed``, default 0.01; at 1, as in ``compare_lammps.py``, the lists are built anew
every few dozen steps), dt = 0.005, velocity Verlet, no reporters, at each N of
``--sizes``, in three configurations:

* ``numba``: a compact velocity Verlet written here (one thread, numba ``njit`` without
  fastmath): a Verlet list (skin 0.3) built from a cell grid when a grain has moved more
  than skin/2, the Hertz law V = K s^(5/2) over its pairs, the box periodic in y as the
  packing's;
* ``plugin 1`` and ``plugin 2``: ``make_simulation(p, dt=0.005, platform="Reference",
  threads=T, integrator="velocity-verlet", contact_force="plugin")``, the plugin's force
  and integrator on T threads (HertzForce's minimum of grains per thread applies: below
  it the step runs on one thread, see HertzForceImpl::minimumGrains).

With ``--apart`` the lattice is spread by 1e-3 σ (positions and box times 1.001): every
neighbour is still listed (the skin is 0.3) but none touches until the front reaches it,
so that the three walk the same list and compute almost no contact: the floor of the list
walk and the integration, which no pair arithmetic can go below.

With ``--busy`` a busy loop runs in another process throughout: another job on one of the
cores, where a helper thread is stopped for whole time slices (the step's threads then
measure that they lose and run on one for a while, see internal/Workers.h).

The three are timed round robin, ``--repeats`` rounds of ``--steps`` steps each (the order
rotated every round, so that a load spike on a shared machine hits all of them); the
median µs/step is printed with the ratios of each round's times, medians over rounds:
plugin 1 / numba, plugin 2 / numba and the speed-up plugin 1 / plugin 2.  Compare only
within one run.  The numba and plugin trajectories are checked to agree (positions to
1e-9 σ after the timed steps) so that both do the same work.

Reduced units throughout (σ = m = K = 1); the output is wall-clock time.

Run
---
From a checkout, with the package installed::

    python benchmarks/bench_threads.py --sizes 4000 16000 64000 256000 --repeats 7 \\
        --json benchmarks/results/bench_threads-2026-12-22.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

import numba

import openmm_granular as g

SPEED = 0.01
DT = 0.005
SKIN = 0.3
ALPHA = 2.5
APART = 1.001  # --apart: the lattice's spread (gaps of 1e-3 σ: listed within the skin)


def lattice(n, spread=1.0):
    """A ``layers`` lattice of about n grains, nx ≈ 10 ny, its positions and box times spread."""
    ny = max(2, round((n / 10) ** 0.5))
    p = g.hexagonal(max(2, round(n / ny)), ny, orientation="layers", mass_disorder=0.1, seed=1)
    if spread == 1.0:
        return p
    return g.Packing(p.positions * spread, p.radii, p.masses, np.asarray(p.box) * spread,
                     p.periodic)


@numba.njit(cache=True)
def _build(x, radii, period_y, reach, start, partners):
    """The Verlet list: pairs i < j within R_i + R_j + skin (y minimum image), CSR."""
    n = x.shape[0]
    lo_x, hi_x = x[:, 0].min(), x[:, 0].max()
    ncx = max(1, int((hi_x - lo_x) / reach))
    ncy = max(1, int(period_y / reach))
    cell = np.empty(n, np.int64)
    counts = np.zeros(ncx * ncy + 1, np.int64)
    for i in range(n):
        cx = min(ncx - 1, int((x[i, 0] - lo_x) / (hi_x - lo_x + 1e-300) * ncx))
        cy = int(np.floor(x[i, 1] / period_y * ncy)) % ncy
        cell[i] = cx + ncx * cy
        counts[cell[i] + 1] += 1
    for c in range(ncx * ncy):
        counts[c + 1] += counts[c]
    order = np.empty(n, np.int64)
    fill = counts[:-1].copy()
    for i in range(n):
        order[fill[cell[i]]] = i
        fill[cell[i]] += 1
    m = 0
    for i in range(n):
        start[i] = m
        ci = cell[i]
        cx, cy = ci % ncx, ci // ncx
        for dy in range(-1, 2):
            y = (cy + dy) % ncy
            for dx in range(-1, 2):
                xx = cx + dx
                if xx < 0 or xx >= ncx:
                    continue
                c2 = xx + ncx * y
                if ncy < 3 and dy != 0 and (cy + dy) % ncy == cy:
                    continue
                for b in range(counts[c2], counts[c2 + 1]):
                    j = order[b]
                    if j <= i:
                        continue
                    ddx = x[j, 0] - x[i, 0]
                    ddy = x[j, 1] - x[i, 1]
                    ddy -= period_y * np.floor(ddy / period_y + 0.5)
                    r = radii[i] + radii[j] + SKIN
                    if ddx * ddx + ddy * ddy < r * r:
                        if m >= partners.shape[0]:
                            return -1
                        partners[m] = j
                        m += 1
    start[n] = m
    return m


@numba.njit(cache=True)
def _forces(x, radii, period_y, start, partners, f):
    n = x.shape[0]
    f[:] = 0.0
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            j = partners[k]
            dx = x[j, 0] - x[i, 0]
            dy = x[j, 1] - x[i, 1]
            dy -= period_y * np.floor(dy / period_y + 0.5)
            r2 = dx * dx + dy * dy
            sigma = radii[i] + radii[j]
            if r2 >= sigma * sigma or r2 == 0.0:
                continue
            r = np.sqrt(r2)
            s = 1.0 - r / sigma
            c = ALPHA * s * np.sqrt(s) / (sigma * r)  # |F| / r, on j
            f[j, 0] += c * dx
            f[j, 1] += c * dy
            f[i, 0] -= c * dx
            f[i, 1] -= c * dy


@numba.njit(cache=True)
def _steps(x, v, f, inverse_mass, radii, period_y, start, partners, built, steps, dt):
    """Velocity Verlet; returns the list's size after the last rebuild (-1: no room)."""
    n = x.shape[0]
    half = 0.25 * SKIN * SKIN
    for _ in range(steps):
        for i in range(n):
            for a in range(2):
                v[i, a] += 0.5 * dt * f[i, a] * inverse_mass[i]
                x[i, a] += dt * v[i, a]
        moved = False
        for i in range(n):
            dx = x[i, 0] - built[i, 0]
            dy = x[i, 1] - built[i, 1]
            if dx * dx + dy * dy > half:
                moved = True
                break
        if moved:
            if _build(x, radii, period_y, 2 * radii.max() + SKIN, start, partners) < 0:
                return -1
            built[:] = x
        _forces(x, radii, period_y, start, partners, f)
        for i in range(n):
            for a in range(2):
                v[i, a] += 0.5 * dt * f[i, a] * inverse_mass[i]
    return start[n]


class NumbaRun:
    """The hand-written step's state (one thread)."""

    def __init__(self, p, velocities):
        self.x = np.array(p.positions, dtype=float)
        self.v = np.array(velocities[:, :2], dtype=float)
        self.f = np.zeros_like(self.x)
        self.inverse_mass = 1.0 / np.asarray(p.masses, dtype=float)
        self.radii = np.asarray(p.radii, dtype=float)
        self.period_y = float(p.box[1])
        self.start = np.zeros(p.n + 1, np.int64)
        self.partners = np.zeros(8 * p.n, np.int64)
        if _build(self.x, self.radii, self.period_y, 2 * self.radii.max() + SKIN, self.start,
                  self.partners) < 0:
            raise RuntimeError("numba list: no room")
        self.built = self.x.copy()
        _forces(self.x, self.radii, self.period_y, self.start, self.partners, self.f)

    def step(self, steps):
        if _steps(self.x, self.v, self.f, self.inverse_mass, self.radii, self.period_y,
                  self.start, self.partners, self.built, steps, DT) < 0:
            raise RuntimeError("numba list: no room")


class PluginRun:
    def __init__(self, p, velocities, threads):
        self.simulation = g.make_simulation(p, dt=DT, platform="Reference", threads=threads,
                                            integrator="velocity-verlet",
                                            contact_force="plugin")
        g.set_velocities(self.simulation, velocities)
        self.integrator = self.simulation.integrator

    def step(self, steps):
        self.integrator.step(steps)

    def positions(self):
        state = self.simulation.context.getState(getPositions=True)
        return np.asarray(state.getPositions(asNumpy=True)._value)[:, :2]


def bench(n, steps, repeats, threads, spread=1.0, speed=SPEED):
    p = lattice(n, spread)
    velocities = g.impulse_velocities(p, speed)
    runs = {"numba": NumbaRun(p, velocities)}
    for t in threads:
        runs[f"plugin {t}"] = PluginRun(p, velocities, t)
    for run in runs.values():
        run.step(20)  # warm: compiled, the lists built, the caches filled
    names = list(runs)
    times = {name: [] for name in names}
    for round_ in range(repeats):
        shift = round_ % len(names)
        for name in names[shift:] + names[:shift]:
            start = time.perf_counter()
            runs[name].step(steps)
            times[name].append(1e6 * (time.perf_counter() - start) / steps)
    # the same work: every run has made 20 + repeats * steps steps of the same problem
    reference = runs["numba"].x
    for name in names[1:]:
        gap = np.abs(runs[name].positions() - reference)
        gap[:, 1] -= p.box[1] * np.round(gap[:, 1] / p.box[1])
        assert np.abs(gap).max() < 1e-9, (name, np.abs(gap).max())
    ratio = lambda a, b: statistics.median(x / y for x, y in zip(times[a], times[b]))
    ratios = {f"{name} / numba": ratio(name, "numba") for name in names[1:]}
    if len(threads) > 1:
        ratios[f"speed-up {threads[-1]} threads"] = ratio(f"plugin {threads[0]}",
                                                           f"plugin {threads[-1]}")
    return dict(n=p.n, steps=steps, repeats=repeats, microseconds=times,
                median={k: statistics.median(v) for k, v in times.items()}, ratios=ratios)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[4000, 16000, 64000, 256000])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--steps", type=int, default=400,
                        help="steps a round at N = 4000 (fewer, in proportion, above)")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--json", default=None, help="write the results here")
    parser.add_argument("--speed", type=float, default=SPEED,
                        help="the impulse U_p (σ/τ; at 1 the front outruns the skin every few "
                             "dozen steps: the list is built anew on the way)")
    parser.add_argument("--apart", action="store_true",
                        help=f"the lattice spread by {APART - 1:.0e} (its neighbours listed, "
                             "none in contact but at the front): the list walk's floor")
    parser.add_argument("--busy", action="store_true",
                        help="a busy loop in another process throughout (another job on a "
                             "core: whether the threads still pay)")
    args = parser.parse_args(argv)
    print(f"# {os.cpu_count()} CPUs; U_p = {args.speed}{', apart' if args.apart else ''}"
          f"{', beside a busy loop' if args.busy else ''}; "
          f"load average {os.getloadavg()[0]:.2f} at the start")
    names = ["numba"] + [f"plugin {t}" for t in args.threads]
    ratio_names = [f"{name} / numba" for name in names[1:]]
    if len(args.threads) > 1:
        ratio_names.append(f"speed-up {args.threads[-1]} threads")
    print("| N | " + " | ".join(f"{name} µs/step" for name in names) + " | "
          + " | ".join(ratio_names) + " |")
    print("|---:" * (1 + len(names) + len(ratio_names)) + "|")
    rows = []
    busy = (subprocess.Popen([sys.executable, "-c", "while True: pass"]) if args.busy else None)
    try:
        for n in args.sizes:
            steps = max(10, args.steps * 4000 // max(n, 4000))
            row = bench(n, steps, args.repeats, args.threads, APART if args.apart else 1.0,
                        args.speed)
            rows.append(row)
            print(f"| {row['n']} | " + " | ".join(f"{row['median'][k]:.0f}" for k in names)
                  + " | " + " | ".join(f"{row['ratios'][k]:.3f}" for k in ratio_names) + " |",
                  flush=True)
    finally:
        if busy is not None:
            busy.kill()
            busy.wait()
    print(f"# load average {os.getloadavg()[0]:.2f} at the end")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(dict(argv=sys.argv[1:], cpus=os.cpu_count(), speed=args.speed,
                           spread=APART if args.apart else 1.0, busy=args.busy,
                           rows=rows), handle, indent=1)


if __name__ == "__main__":
    main()
