"""Where the streaming reporters' overhead goes: inside the integrator's steps or outside them.

The bare configuration (a) and the reporters of ``--protocol`` (case (b) of
``bench_reporters.py``, whose problem, configurations and intervals this script borrows) are
timed in rounds of ``--steps`` steps, side by side in a seeded random order, with every
``integrator.step`` call timed as well.  Printed, as medians over the rounds of each call
against the bare call of the same round (reduced units: µs of wall clock per step):

* the overhead of (b), as ``bench_reporters.py``'s paired median;
* the integrator's own time in (b) against (a): negative where a report's force evaluation
  is the one the next step reuses (the leapfrog's host read), positive where the steps
  after a report run slower (caches, branch predictors);
* the time outside the integrator, per cent of the bare step: the reports themselves
  (OpenMM's ``getState``, the reporters' Python and the plugin's read).

Run::

    python benchmarks/bench_report_split.py --protocol fig2 --n 4000 --steps 200 --rounds 100

The machine is shared: compare numbers of one run only.
"""

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import bench_reporters as br


def split(n, steps, rounds, seed=0):
    """Time (a) and (b) in ``rounds`` rounds of ``steps`` steps each.

    Parameters
    ----------
    n : int
        Number of grains (rounded to a lattice as ``bench_reporters.py`` does).
    steps, rounds : int
        Steps per timed call (a multiple of the longest report interval) and rounds.
    seed : int
        Seed of the rounds' order.

    Returns
    -------
    dict
        ``total``, ``inside`` (arrays of seconds, one per round) for ``none`` and ``all``.
    """
    _, _, packing, dt, bins, v0 = br.problem(n)
    folder = Path(tempfile.mkdtemp())
    cases = {}
    for name in ("none", "all"):
        (folder / name).mkdir()
        cases[name] = br._Case(name, packing, v0, dt, bins, folder / name, "Reference", 1,
                               br.FLUSH_SECONDS)
        br._paths(name)
        cases[name].simulation.step(br.WARMUP_STEPS)
    inside = [0.0]
    classes = {type(c.simulation.integrator) for c in cases.values()}
    originals = {cls: cls.step for cls in classes}

    def timed(step):
        def call(self, k):
            t0 = time.perf_counter()
            try:
                return step(self, k)
            finally:
                inside[0] += time.perf_counter() - t0
        return call

    for cls in classes:
        cls.step = timed(originals[cls])
    out = {name: {"total": [], "inside": []} for name in cases}
    try:
        rng = np.random.default_rng(seed)
        for _ in range(rounds):
            for name in rng.permutation(list(cases)):
                inside[0] = 0.0
                br._paths(name)
                t0 = time.perf_counter()
                cases[name].simulation.step(steps)
                out[name]["total"].append(time.perf_counter() - t0)
                out[name]["inside"].append(inside[0])
    finally:
        for cls in classes:
            cls.step = originals[cls]
    for case in cases.values():
        case.finish()
    return {name: {k: np.array(v) for k, v in d.items()} for name, d in out.items()}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--protocol", choices=("fig2", "fig3"), default="fig2")
    parser.add_argument("--n", type=int, default=4000, help="grains (default 4000)")
    parser.add_argument("--steps", type=int, default=200,
                        help="steps per timed call (default 200)")
    parser.add_argument("--rounds", type=int, default=100, help="rounds (default 100)")
    args = parser.parse_args()
    br.use_protocol(args.protocol)
    if args.steps % br.PERIOD:
        parser.error(f"--steps must be a multiple of {br.PERIOD} (the longest report interval)")
    t = split(args.n, args.steps, args.rounds)
    bare, total = t["none"]["total"], t["all"]["total"]
    inside = t["all"]["inside"] / t["none"]["inside"] - 1
    outside = (total - t["all"]["inside"]) / bare
    print(f"N = {args.n}, {args.protocol}, {args.rounds} rounds of {args.steps} steps; "
          f"bare {np.median(bare) / args.steps * 1e6:.1f} µs/step")
    print(f"  overhead of the reporters, paired median: {100 * np.median(total / bare - 1):+.1f} %")
    print(f"  the integrator's own time with them:      {100 * np.median(inside):+.1f} %")
    print(f"  time outside the integrator:              {100 * np.median(outside):.1f} % "
          f"of the bare step (bare: {100 * np.median(1 - t['none']['inside'] / bare):.2f} %)")


if __name__ == "__main__":
    main()
