"""Two commits of the package side by side: the bare step and the reporters' overhead.

What it measures
----------------
For two git refs (``before`` and ``after``), a detached worktree of each in a temporary
folder, and in each worktree its own ``benchmarks/bench_reporters.py`` (so each commit is
timed by the benchmark of its own time, against its own module paths), run by this
interpreter with the worktree's package first on its path: the ``none`` configuration is the
bare step (no reporters), ``all`` the streaming reporters at the intervals of the protocol
(``fig2``: bins and thermo every 50 steps; ``fig3``: bins and thermo every 200, currents
every 20).  The invocations alternate, before and after, protocol by protocol, for
``--rounds`` rounds (the order reversed every other round), so that a load spike on the
shared machine hits both; a first, untimed invocation of each worktree builds its plugin
and numba caches.  Printed: per protocol and N, the bare step (µs/step, the lower decile
of the timed calls over all rounds) of each commit and their ratio, and the overhead of
``all`` of each.

Reduced units throughout (σ = m = K = 1); the output is wall-clock time: compare only
within one run.

Run
---
From a checkout (the refs are resolved there)::

    python benchmarks/bench_checkouts.py 26afb6c HEAD --sizes 4000 16000 64000 \\
        --json checkouts.json -- --platform Reference --threads 1 --steps 1000 \\
        --large-steps 1000 --repeats 5 --no-alone

Arguments after ``--`` go to both ``bench_reporters.py`` runs unchanged.  One commit's
portable plugin against its build for this CPU (the same ref twice)::

    python benchmarks/bench_checkouts.py HEAD HEAD --after-env GRANULAR_NATIVE=1 -- ...
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
PROTOCOLS = ("fig2", "fig3")
#: Runs a script of a worktree against the worktree's package: an editable install's
#: import hook (which would find the installed checkout first) is taken out of the way.
BOOT = ("import runpy, sys\n"
        "sys.meta_path[:] = [f for f in sys.meta_path if '__editable__' not in "
        "getattr(f, '__module__', '') and '__editable__' not in str(f)]\n"
        "tree, script = sys.argv[1], sys.argv[2]\n"
        "sys.path.insert(0, tree)\n"
        "sys.argv = sys.argv[2:]\n"
        "runpy.run_path(script, run_name='__main__')\n")


def _worktree(ref, folder, label):
    path = Path(folder) / label
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), ref],
                   check=True, capture_output=True)
    return path


def _bench(tree, protocol, sizes, extra, out, env=None):
    """One ``bench_reporters.py`` of ``tree`` (``env``: variables added); its rows."""
    command = [sys.executable, "-c", BOOT, str(tree), str(tree / "benchmarks" / "bench_reporters.py"),
               "--protocol", protocol, "--sizes", *map(str, sizes), "--json", str(out), *extra]
    subprocess.run(command, check=True, cwd=tree, stdout=subprocess.DEVNULL,
                   env={**os.environ, **(env or {})})
    with open(out, encoding="utf-8") as fh:
        return json.load(fh)["rows"]


def _which(tree, folder):
    """The package the worktree's scripts import (it must be the tree's own)."""
    script = Path(folder) / "which.py"
    script.write_text("import openmm_granular, sys; sys.stdout.write(openmm_granular.__file__)")
    out = subprocess.run([sys.executable, "-c", BOOT, str(tree), str(script)], check=True,
                         capture_output=True, text=True).stdout
    if not Path(out).resolve().is_relative_to(tree.resolve()):
        raise RuntimeError(f"the worktree {tree} imports {out}, not its own package")


def compare(before, after, *, sizes, rounds, extra, folder, after_env=None):
    """Samples of both commits, alternated; returns the comparison rows.  ``after_env``:
    environment variables for the after commit's runs only (e.g. its plugin's flags)."""
    trees = {label: _worktree(ref, folder, label) for label, ref in (("before", before),
                                                                      ("after", after))}
    envs = {"before": {}, "after": dict(after_env or {})}
    for label, tree in trees.items():
        _which(tree, folder)
        _bench(tree, "fig2", sizes[:1], extra, Path(folder) / "warmup.json",
               envs[label])  # builds the plugin and numba caches
    samples = {}
    for k in range(rounds):
        order = list(trees) if k % 2 == 0 else list(trees)[::-1]
        for protocol in PROTOCOLS:
            for label in order:
                out = Path(folder) / f"{label}-{protocol}-{k}.json"
                for row in _bench(trees[label], protocol, sizes, extra, out, envs[label]):
                    key = (protocol, row["n"], label)
                    entry = samples.setdefault(key, {"none": [], "all": []})
                    entry["none"] += row["none_samples_us_per_step"]
                    entry["all"] += row["all_samples_us_per_step"]
                print(f"# round {k + 1}/{rounds}: {protocol} {label} done", file=sys.stderr,
                      flush=True)
    rows = []
    for protocol in PROTOCOLS:
        for n in sorted({key[1] for key in samples if key[0] == protocol}):
            row = {"protocol": protocol, "n": n}
            for label in trees:
                entry = samples[(protocol, n, label)]
                bare = float(np.quantile(entry["none"], 0.1))
                full = float(np.quantile(entry["all"], 0.1))
                row[f"{label}_bare_us"] = bare
                row[f"{label}_overhead_percent"] = (full / bare - 1.0) * 100.0
            row["bare_ratio"] = row["after_bare_us"] / row["before_bare_us"]
            rows.append(row)
    return rows


def markdown(rows, before, after):
    """The comparison as a Markdown table."""
    lines = [f"| protocol | N | bare step {before} (µs) | bare step {after} (µs) | after/before "
             f"| reporters {before} | reporters {after} |", "|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['protocol']} | {r['n']} | {r['before_bare_us']:.1f} | "
                     f"{r['after_bare_us']:.1f} | {r['bare_ratio']:.3f} | "
                     f"{r['before_overhead_percent']:+.1f} % | "
                     f"{r['after_overhead_percent']:+.1f} % |")
    return "\n".join(lines)


def main(argv=None):
    """Parse the arguments, run both commits alternately, print the table."""
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    argv = argv[:argv.index("--")] if "--" in argv else argv
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("before", help="git ref of the earlier commit")
    parser.add_argument("after", help="git ref of the later commit")
    parser.add_argument("--sizes", type=int, nargs="+", default=[4000, 16000, 64000])
    parser.add_argument("--rounds", type=int, default=2, help="alternations (default 2)")
    parser.add_argument("--json", metavar="PATH", default=None, help="write the rows here")
    parser.add_argument("--after-env", metavar="NAME=VALUE", action="append", default=[],
                        help="an environment variable for the after commit's runs only "
                             "(e.g. GRANULAR_NATIVE=1: its plugin compiled for this CPU)")
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error("--rounds must be >= 1")
    if any("=" not in item for item in args.after_env):
        parser.error("--after-env takes NAME=VALUE")
    after_env = dict(item.split("=", 1) for item in args.after_env)
    with tempfile.TemporaryDirectory(prefix="bench_checkouts-") as folder:
        try:
            rows = compare(args.before, args.after, sizes=args.sizes, rounds=args.rounds,
                           extra=extra, folder=folder, after_env=after_env)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "prune"], check=False)
    after_label = " ".join([args.after] + [f"{k}={v}" for k, v in after_env.items()])
    print(markdown(rows, args.before, after_label))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"before": args.before, "after": args.after, "extra": extra,
                       "after_env": after_env,
                       "rows": rows}, fh, indent=2)


if __name__ == "__main__":
    main()
