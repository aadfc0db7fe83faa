"""``openmm-granular platforms``, ``build-plugin``, ``sweep`` and ``render``.

Reduced units throughout: σ, m, K, τ.
"""

from __future__ import annotations

import sys
from pathlib import Path

from .common import COUNT, EXIT_FAILURE, EXIT_USAGE, PROG, checked, dask_options, fail

__all__ = ["add"]


def add(commands):
    """Register ``build-plugin``, ``platforms``, ``sweep`` and ``render``."""
    p = commands.add_parser(
        "build-plugin", help="compile the native Hertz force (done on first use otherwise)",
        description="Compile the C++ Hertz force (openmm_granular/engine/cpp) with CMake "
        "against the OpenMM that Python imports, into the plugin cache "
        "($GRANULAR_PLUGIN_CACHE, else $XDG_CACHE_HOME/openmm-granular, default "
        "~/.cache/openmm-granular), and load it (the one pip install built, where it fits "
        "this OpenMM).")
    p.add_argument("--rebuild", action="store_true", help="compile even if it is cached")
    p.add_argument("--verbose", action="store_true", help="show CMake's output")
    p.set_defaults(handler=_build_plugin)


    p = commands.add_parser("platforms", help="list the OpenMM platforms that load here",
                            description="List the OpenMM platforms that loaded on this "
                            "machine, fastest first, with the precisions they compute in.")
    p.set_defaults(handler=_platforms)


    p = commands.add_parser(
        "sweep", help="many impulse or fluid-state runs (parameters × seeds) on Dask; an "
        "index of results",
        description="Run every combination of a sweep spec (TOML: [sweep] out, seeds; [base] "
        "the parameters of every run, task = \"impulse\" or \"fluid\"; [vary] lists or "
        "ranges {start, stop, num[, log]}) on "
        "a local Dask cluster or a scheduler's workers. Complete runs are reused, "
        "interrupted ones resumed; writes <out>/index.csv and <out>/ensemble.csv.")
    p.add_argument("spec", metavar="SPEC", help="the sweep spec (TOML)")
    dask_options(p, 2, "local Dask worker processes (default 2)")
    p.add_argument("--platform", default=None, metavar="NAME",
                   help="OpenMM platform of every run (default: the spec's, else auto)")
    p.add_argument("--max-runs", type=COUNT, default=None, metavar="N",
                   help="allow up to N runs (default: the spec's [sweep] max_runs, else "
                   "10000); the count and the work are printed before anything starts")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar over runs and no dashboard (--quiet implies it)")
    p.set_defaults(handler=_sweep)


    p = commands.add_parser(
        "render", help="pictures of the grains of a run (and an animation)",
        description="Draw a run's grains as disks coloured by |v|/U_p at three moments, "
        "from the run's mdtraj trajectory (a run made with --trajectory).")
    p.add_argument("run", metavar="RUN", help="run file with a trajectory")
    p.add_argument("--out", default=None, metavar="PNG",
                   help="the picture (default: RUN with _snapshots.png)")
    p.add_argument("--fractions", default="0.15,0.5,1",
                   type=checked(lambda t: [float(x) for x in t.split(",")],
                                 lambda v: all(0 <= x <= 1 for x in v), "in [0, 1]"),
                   help="moments as fractions of the recorded time (default 0.15,0.5,1)")
    p.add_argument("--animate", default=None, metavar="MOVIE",
                   help="also write every frame to MOVIE (.gif, or .mp4 with ffmpeg)")
    p.set_defaults(handler=_render)


def _build_plugin(args):
    from ..engine.law import plugin

    try:
        built = plugin.build(rebuild=args.rebuild, verbose=args.verbose)
        path = plugin.load(allow_build=False)  # the installed one, where it fits
    except plugin.PluginUnavailable as error:
        print(f"{PROG} build-plugin: {error}", file=sys.stderr)
        return 1
    print(f"Hertz plugin: {path}" + ("" if path == built else f" (built: {built})"))
    print(f"device kernels: {', '.join(plugin.device_platforms()) or 'none'}")
    return 0


def _platforms(args):
    import openmm

    from ..engine.law.system import FIXED_PRECISION, PLATFORMS, available_platforms

    names = sorted(available_platforms(),
                   key=lambda n: -openmm.Platform.getPlatformByName(n).getSpeed())
    from ..engine.law import plugin

    for name in names:
        precision = FIXED_PRECISION.get(name, "single, mixed (default), double")
        force = {"plugin": "native HertzForce", "custom": "CustomNonbondedForce"}[
            plugin.resolve("auto", name)]
        print(f"{name:<10} precision: {precision}; Hertz force (auto): {force}")
    missing = [n for n in PLATFORMS if n not in names]
    if missing:
        print(f"not available here: {', '.join(missing)}")
    print(f"Hertz plugin: {plugin.status()}")
    return 0


def _sweep(args):
    from ..workflow.sweep import SCALING_COLUMNS, load_spec, sweep

    try:
        folder = load_spec(args.spec)["out"]
        rows = sweep(args.spec, workers=args.workers, scheduler=args.scheduler,
                     platform=args.platform, max_runs=args.max_runs,
                     progress=not args.no_progress)
    except (ValueError, FileNotFoundError) as exc:
        return fail(exc, EXIT_USAGE)
    except KeyboardInterrupt:
        return fail("interrupted; complete runs are kept (rerun to resume)", 130)
    except RuntimeError as exc:  # SweepInterrupted: the scheduler was lost
        return fail(exc, EXIT_FAILURE)
    counts = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    print(f"{len(rows)} runs ({', '.join(f'{n} {k}' for k, n in counts.items())}) -> "
          f"{folder / 'index.csv'}")
    if (folder / "scaling.csv").exists():
        import csv

        with open(folder / "scaling.csv") as f:
            for e in csv.DictReader(f):
                at = ", ".join(f"{k} = {v}" for k, v in e.items() if k not in SCALING_COLUMNS)
                seeds = f"{e['seeds']} seed{'' if e['seeds'] == '1' else 's'}"
                print(f"  {e['quantity']} ∝ {e['x']}^a{f' ({at})' if at else ''}: a = "
                      f"{float(e['exponent']):.4g} ± {float(e['exponent_error']):.2g} "
                      f"({seeds}; per-seed fit error {float(e['fit_error']):.2g}, "
                      f"s.e. over seeds {float(e['seed_error']):.2g})")
    return 0


def _render(args):
    from ..analysis.render import animate, snapshots

    out = args.out or str(Path(args.run).with_suffix("")) + "_snapshots.png"
    try:
        times = snapshots(args.run, out, fractions=args.fractions)
        if args.animate:
            animate(args.run, args.animate)
    except (ValueError, FileNotFoundError, OSError) as exc:
        return fail(exc, EXIT_USAGE)
    print(f"-> {out} (t = {', '.join(f'{t:.4g}' for t in times)} τ)"
          + (f", {args.animate}" if args.animate else ""))
    return 0
