"""What one σ_xy report of a strain experiment costs: a fresh sheared search against the meter.

For each N, a jammed packing (``jammed(n, 1e-2, seed=1)``, periodic) is sheared affinely by
γ = 0.01 and given random velocities (seeded, 0.05 σ/τ); σ_xy is then measured

* ``fresh``: :func:`openmm_granular.engine.run.sheared.shear_stress` without a neighbour list: a
  cKDTree search of the sheared box every call (the strain experiments before 2026-12-15);
* ``meter``: :func:`openmm_granular.engine.run.sheared.stress_meter`: the candidate pairs kept
  between calls (here never searched again: the grains do not move between calls, as in a
  report interval shorter than the skin's travel time), a compiled sum over them.

The two are timed round robin, ``repeats`` times each; the table gives the lower decile
(the machine is shared: its noise only adds time) and their ratio, and checks that they
agree to 1e-10.  One report of the Fig. 3 square-wave strain comes every 20 steps; the
column "per step" spreads the report over them.

Numbers are wall-clock on whatever machine runs it: compare only within one run.
Reduced units: σ, m, K, τ.

Usage::

    python benchmarks/bench_shear.py [--sizes 4000 16000] [--repeats 30] [--json FILE]
"""

import argparse
import json
import time

import numpy as np

from openmm_granular.engine.law.forces import ContactLaw
from openmm_granular.engine.model.jamming import jammed
from openmm_granular.engine.run.sheared import shear_stress, stress_meter


def measure(n, repeats, gamma=0.01, interval=20):
    """Lower-decile µs per call of the fresh search and of the meter, and their ratio."""
    p = jammed(n, 1e-2, seed=1)
    law = ContactLaw(p.radii, 1.0, 2.5, True)
    rng = np.random.default_rng(0)
    v = rng.normal(scale=0.05, size=(p.n, 2))
    x = p.positions.copy()
    x[:, 0] += gamma * x[:, 1]
    meter = stress_meter(p, law, gamma)
    fast = meter(x, v, gamma)  # compiles, and searches the candidates once
    exact = shear_stress(x, v, p.masses, p.radii, p.box, gamma, law)
    if not np.isclose(fast, exact, rtol=1e-10, atol=1e-14):
        raise AssertionError(f"N = {n}: meter {fast!r} != fresh search {exact!r}")
    times = {"fresh": [], "meter": []}
    for _ in range(repeats):
        t = time.perf_counter()
        shear_stress(x, v, p.masses, p.radii, p.box, gamma, law)
        times["fresh"].append(time.perf_counter() - t)
        t = time.perf_counter()
        meter(x, v, gamma)
        times["meter"].append(time.perf_counter() - t)
    low = {k: float(np.quantile(v, 0.1)) * 1e6 for k, v in times.items()}
    return dict(n=n, fresh_us=low["fresh"], meter_us=low["meter"],
                ratio=low["fresh"] / low["meter"], per_step_fresh_us=low["fresh"] / interval,
                per_step_meter_us=low["meter"] / interval)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[4000, 16000])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--json", default=None, help="write the rows to this file")
    args = parser.parse_args(argv)
    rows = [measure(n, args.repeats) for n in args.sizes]
    print(f"{'N':>7} {'fresh (µs)':>11} {'meter (µs)':>11} {'ratio':>7} "
          f"{'per step, fresh':>16} {'per step, meter':>16}")
    for r in rows:
        print(f"{r['n']:>7} {r['fresh_us']:>11.0f} {r['meter_us']:>11.0f} {r['ratio']:>7.1f} "
              f"{r['per_step_fresh_us']:>16.1f} {r['per_step_meter_us']:>16.1f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(dict(benchmark="bench_shear", rows=rows), f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
