"""The ``openmm-granular`` command.

::

    openmm-granular impulse [options]   hit a packing with an impulse, write a run file
    openmm-granular resume RUN          continue an interrupted run from its checkpoint
    openmm-granular platforms           list the OpenMM platforms that load here
    openmm-granular reproduce [options] every protocol of the paper, then the report
    openmm-granular sweep SPEC          parameters × seeds on Dask, an index of results
    openmm-granular report DIR          rebuild the report from DIR without rerunning
    openmm-granular render RUN          pictures (and an animation) of a run's grains
    openmm-granular --version

User errors (a bad value, an unavailable platform, a time step beyond the stability
limit, an existing output file) end with one line ``openmm-granular: error: ...`` on
stderr and exit status 2; the package's own ``ValueError`` messages (``PackingError``,
``PlatformError``, ...) are printed unchanged.  A run that fails once started (a grain
leaves the domain, OpenMM fails) exits with status 1; the run file keeps the reports
written up to then.

Reduced units throughout: lengths in σ (mean diameter), masses in m (mean mass),
energies in K, time in τ = σ (m/K)^{1/2}, velocities in σ/τ.
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path

import openmm
from tqdm.auto import tqdm

from . import __version__
from .engine.impulse import DEFAULT_IMPACT_SPEED
from .engine.integrators import MIN_STEPS_PER_COLLISION, STEPS_PER_COLLISION
from .engine.lattices import ORIENTATIONS, chain, hexagonal
from .engine.plugin import CONTACT_FORCES
from .engine.reporters import DomainError
from .engine.run import resume_run, run_impulse
from .engine.simulation import INTEGRATORS
from .engine.system import FIXED_PRECISION, PLATFORMS, PRECISIONS, available_platforms

__all__ = ["main"]

PROG = "openmm-granular"

#: Exit status of a usage error or a bad input.
EXIT_USAGE = 2

#: Exit status of a run that failed once started.
EXIT_FAILURE = 1

#: Default lattice sizes of ``openmm-granular impulse`` (a run of a few seconds).
DEFAULT_NX, DEFAULT_NY, DEFAULT_N = 60, 8, 100


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line, ``openmm-granular: error: ...``."""

    def error(self, message):
        self.exit(EXIT_USAGE, f"{PROG}: error: {message} (see '{self.prog} --help')\n")


def _checked(convert, test, allowed):
    """An argparse ``type`` that converts, then refuses values failing ``test``."""

    def parse(text):
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {allowed}") from None
        if not test(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not {allowed}")
        return value

    return parse


# Only the options whose package parameter has another name (--epsilon is mass_disorder,
# --up impact_speed, --time duration, --bin-width bin_width), or whose package check comes
# too late (interval, seed), are checked here; run_impulse and the lattice builders check
# the rest, naming nx, ny, n, dt, steps, platform, precision and threads as the options do.
_NONNEGATIVE = _checked(float, lambda v: math.isfinite(v) and v >= 0, "a finite number >= 0")
_POSITIVE = _checked(float, lambda v: math.isfinite(v) and v > 0, "a finite number > 0")
_COUNT = _checked(int, lambda v: v >= 1, "an integer >= 1")
_SEED = _checked(int, lambda v: v >= 0, "an integer >= 0")


def _dask_options(p, workers, help):
    """``--workers N`` (a local Dask cluster) or ``--scheduler ADDRESS``, not both."""
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_checked(int, lambda v: v >= 1, ">= 1"),
                       default=workers, metavar="N", help=help)
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="a running Dask scheduler (tcp://host:8786) whose workers see "
                       "the same file system")


def _parser():
    parser = _Parser(prog=PROG, description="Fragile granular matter (Hertzian disks at "
                     "zero pressure) simulated with OpenMM.  Reduced units: σ (mean "
                     "diameter), m (mean mass), K (contact stiffness), τ = σ (m/K)^{1/2}.")
    parser.add_argument("--version", action="version",
                        version=f"%(prog)s {__version__} (OpenMM {openmm.__version__})")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                     parser_class=_Parser)

    p = commands.add_parser(
        "impulse", help="hit the leftmost bin of a packing and integrate (writes a run file)",
        description="Give every grain of the leftmost bin the speed U_p along x, integrate "
        "the Newtonian (energy-conserving) dynamics with OpenMM and stream the bin-averaged "
        "velocity profile and the energies into an HDF5 run file.  Reduced units: σ, m, K, τ.")
    g = p.add_argument_group("packing")
    g.add_argument("--packing", choices=("hexagonal", "chain"), default="hexagonal",
                   help="hexagonal lattice periodic in y, or 1D chain along x (default: "
                   "hexagonal)")
    g.add_argument("--nx", type=int, help=f"hexagonal: lattice size along x, in layers or "
                   f"grains per row (default {DEFAULT_NX})")
    g.add_argument("--ny", type=int, help=f"hexagonal: lattice size along y, in grains per "
                   f"layer or rows; even for 'rows' (default {DEFAULT_NY})")
    g.add_argument("--n", type=int, help=f"chain: number of beads (default {DEFAULT_N})")
    g.add_argument("--orientation", choices=ORIENTATIONS,
                   help="hexagonal: 'layers' (close-packed rows along y, layers ⊥ impact; "
                   "default) or 'rows' (close-packed rows along x)")
    g.add_argument("--epsilon", type=_NONNEGATIVE, default=0.0, metavar="EPS",
                   help="mass disorder ε: standard deviation of the relative grain mass "
                   "m_i = 1 + ε ξ_i, in m; the package's mass_disorder (default 0: uniform)")
    g.add_argument("--mass-distribution", choices=("normal", "truncated"), default="normal",
                   help="normal, or normal truncated to [0.1, 1.9] m; the package's "
                   "mass_distribution (default: normal)")
    g.add_argument("--seed", type=_SEED, help="seed of the masses (default: drawn, and "
                   "recorded in the run file)")

    g = p.add_argument_group("run")
    g.add_argument("--up", type=_POSITIVE, default=DEFAULT_IMPACT_SPEED, metavar="U_P",
                   help=f"impact speed U_p in σ/τ (default {DEFAULT_IMPACT_SPEED:g})")
    length = g.add_mutually_exclusive_group()
    length.add_argument("--time", type=_POSITIVE, metavar="T",
                        help="simulated time in τ (default: 0.8 × the time a Nesterenko "
                        "wave of speed ∝ U_p^{1/5} takes to cross the packing)")
    length.add_argument("--steps", type=int, metavar="N", help="number of time steps")
    g.add_argument("--dt", type=float, help=f"time step in τ (default: t_c/"
                   f"{STEPS_PER_COLLISION} for the lightest pair colliding at U_p; refused "
                   f"beyond t_c/{MIN_STEPS_PER_COLLISION})")
    g.add_argument("--platform", default="auto",
                   help="OpenMM platform (default: auto, Reference with the native Hertz "
                   "plugin, else CPU; see 'openmm-granular platforms')")
    g.add_argument("--precision", choices=PRECISIONS,
                   help="GPU platforms only (default: mixed); CPU is always mixed, "
                   "Reference always double")
    g.add_argument("--threads", type=int, help="host platforms: threads of the CPU platform "
                   "and of the plugin's pair loop (default: OpenMM's; the plugin's 1)")
    g.add_argument("--integrator", choices=INTEGRATORS, default="verlet",
                   help="OpenMM's leapfrog Verlet (velocities synchronised when read) or "
                   "velocity Verlet (default: verlet)")
    g.add_argument("--contact-force", choices=CONTACT_FORCES,
                   help="the Hertz force: the native plugin, OpenMM's CustomNonbondedForce, "
                   "or auto (the plugin on Reference and CPU when it builds, and on GPU "
                   "platforms with its device kernel; default: $GRANULAR_CONTACT_FORCE or auto)")

    g = p.add_argument_group("output")
    g.add_argument("--bin-width", type=_POSITIVE, default=1.0, metavar="W",
                   help="bin width along x in σ (default 1)")
    g.add_argument("--interval", type=_COUNT, metavar="K",
                   help="time steps between bin-profile reports (default: about 200 reports "
                   "per run)")
    g.add_argument("--thermo-interval", type=_COUNT, metavar="K",
                   help="time steps between energy/stress reports (default: --interval)")
    g.add_argument("--n-max", type=_COUNT, metavar="N",
                   help="also stream the current densities j(k), k = 2πn/L_x, n = 1…N "
                   "(default: off)")
    g.add_argument("--current-interval", type=_COUNT, metavar="K",
                   help="time steps between current-density reports (default: --interval)")
    g.add_argument("--checkpoint-interval", type=_COUNT, metavar="K",
                   help="time steps between checkpoints beside the run file, for "
                   "'openmm-granular resume' (default: ten per run)")
    g.add_argument("--trajectory", metavar="PATH",
                   help="also write the full trajectory (mdtraj HDF5, synchronous velocities)")
    g.add_argument("--out", default="impulse.h5", metavar="PATH",
                   help="run file to write (default: impulse.h5)")
    g.add_argument("--overwrite", action="store_true", help="replace an existing run file")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=_impulse)

    p = commands.add_parser(
        "resume", help="continue an interrupted run file from its last checkpoint",
        description="Rebuild an interrupted run from the packing and parameters in its run "
        "file, restore its last checkpoint (<RUN>.chk), drop the rows written after it and "
        "continue the same file to the planned end.")
    p.add_argument("run", metavar="RUN", help="run file written by 'openmm-granular impulse'")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=_resume)

    p = commands.add_parser(
        "build-plugin", help="compile the native Hertz force (done on first use otherwise)",
        description="Compile the C++ Hertz force (openmm_granular/cpp) with CMake against "
        "the OpenMM that Python imports, into the plugin cache ($GRANULAR_PLUGIN_CACHE, "
        "default ~/.cache/openmm-granular), and load it.")
    p.add_argument("--rebuild", action="store_true", help="compile even if it is cached")
    p.add_argument("--verbose", action="store_true", help="show CMake's output")
    p.set_defaults(handler=_build_plugin)

    p = commands.add_parser("platforms", help="list the OpenMM platforms that load here",
                            description="List the OpenMM platforms that loaded on this "
                            "machine, fastest first, with the precisions they compute in.")
    p.set_defaults(handler=_platforms)

    from .paper import registry

    p = commands.add_parser(
        "run", help="run one protocol of the paper (fig2a, fig3b, chain_1d, ...)",
        description="Run one protocol of the paper with its packaged parameter file (or "
        "--config FILE) into --out DIR; --quick applies the file's [quick] table. "
        f"Protocols: {', '.join(registry.names())}.",
        add_help=False)
    p.add_argument("protocol", metavar="NAME", choices=registry.names(),
                   help="the protocol (see the registry)")
    p.add_argument("options", nargs=argparse.REMAINDER,
                   help="the protocol's own options: [--quick] [--config FILE] [--out DIR] "
                   "(NAME --help lists them)")
    p.set_defaults(handler=_run_protocol)

    p = commands.add_parser(
        "reproduce", help="run every protocol of the paper and write the report",
        description="Run the paper's protocols (Fig. 2a, its inset, 2b, 2c, the 1D appendix "
        "checks, Fig. 3a-c, the fluid state, and snapshots of the grains) into DIR, skipping "
        "those already complete there, then write DIR/report.md and DIR/report.html: each "
        "claim of the paper beside our measurement. --quick (the default): about 3 min on "
        "2 cores; --full: the paper's sizes, for a GPU or a cluster.")
    size = p.add_mutually_exclusive_group()
    size.add_argument("--quick", dest="quick", action="store_true", default=True,
                      help="smaller systems, fewer seeds, same code (default)")
    size.add_argument("--full", dest="quick", action="store_false",
                      help="the paper's sizes (N = 4000, long records)")
    p.add_argument("--out", default="reproduction", metavar="DIR",
                   help="output folder (default: reproduction)")
    p.add_argument("--platform", default=None, metavar="NAME",
                   help="OpenMM platform for every protocol (default: each parameter file's)")
    _dask_options(p, 1, "protocol groups run at once on a local Dask cluster of N "
                  "processes (default 1: in this process)")
    p.add_argument("--only", default=None, metavar="LIST",
                   help="comma-separated protocols, e.g. fig2a,fig3b (default: all)")
    p.set_defaults(handler=_reproduce)

    p = commands.add_parser(
        "sweep", help="many impulse or fluid-state runs (parameters × seeds) on Dask; an "
        "index of results",
        description="Run every combination of a sweep spec (TOML: [sweep] out, seeds; [base] "
        "the parameters of every run, task = \"impulse\" or \"fluid\"; [vary] lists or "
        "ranges {start, stop, num[, log]}) on "
        "a local Dask cluster or a scheduler's workers. Complete runs are reused, "
        "interrupted ones resumed; writes <out>/index.csv and <out>/ensemble.csv.")
    p.add_argument("spec", metavar="SPEC", help="the sweep spec (TOML)")
    _dask_options(p, 2, "local Dask worker processes (default 2)")
    p.add_argument("--platform", default=None, metavar="NAME",
                   help="OpenMM platform of every run (default: the spec's, else auto)")
    p.set_defaults(handler=_sweep)

    p = commands.add_parser(
        "report", help="rebuild the report from a reproduction folder, without rerunning",
        description="Read the protocol summaries (JSON) under DIR and write DIR/report.md "
        "and DIR/report.html.")
    p.add_argument("folder", metavar="DIR", help="a folder written by 'reproduce'")
    p.set_defaults(handler=_report)

    p = commands.add_parser(
        "render", help="pictures of the grains of a run (and an animation)",
        description="Draw a run's grains as disks coloured by |v|/U_p at three moments, "
        "from the run's mdtraj trajectory (a run made with --trajectory).")
    p.add_argument("run", metavar="RUN", help="run file with a trajectory")
    p.add_argument("--out", default=None, metavar="PNG",
                   help="the picture (default: RUN with _snapshots.png)")
    p.add_argument("--fractions", default="0.15,0.5,1",
                   type=_checked(lambda t: [float(x) for x in t.split(",")],
                                 lambda v: all(0 <= x <= 1 for x in v), "in [0, 1]"),
                   help="moments as fractions of the recorded time (default 0.15,0.5,1)")
    p.add_argument("--animate", default=None, metavar="MOVIE",
                   help="also write every frame to MOVIE (.gif, or .mp4 with ffmpeg)")
    p.set_defaults(handler=_render)
    return parser


def _packing(args):
    """The packing the options describe; refuses options of the other kind of packing."""
    if args.packing == "chain":
        extra = [f"--{k}" for k in ("nx", "ny", "orientation") if getattr(args, k) is not None]
        if extra:
            raise ValueError(f"{', '.join(extra)} {'apply' if len(extra) > 1 else 'applies'} "
                             f"to --packing hexagonal only; a chain takes --n")
        return chain(DEFAULT_N if args.n is None else args.n, mass_disorder=args.epsilon,
                     mass_distribution=args.mass_distribution, seed=args.seed)
    if args.n is not None:
        raise ValueError("--n applies to --packing chain only; a hexagonal lattice takes "
                         "--nx and --ny")
    return hexagonal(DEFAULT_NX if args.nx is None else args.nx,
                     DEFAULT_NY if args.ny is None else args.ny,
                     orientation=args.orientation or ORIENTATIONS[0],
                     mass_disorder=args.epsilon, mass_distribution=args.mass_distribution,
                     seed=args.seed)


def _check_output(out):
    if out.is_dir():
        raise ValueError(f"--out {out} is a folder; give a file name")
    if not out.parent.is_dir():
        raise ValueError(f"--out {out}: folder {out.parent} does not exist")


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """Warnings as one line, printed above the progress bar."""
    tqdm.write(f"{PROG}: warning: {message}", file=sys.stderr)


def _impulse(args):
    out = Path(args.out)
    try:
        _check_output(out)
        packing = _packing(args)
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            run = run_impulse(
                packing, args.up, duration=args.time, steps=args.steps, dt=args.dt,
                platform=args.platform, precision=args.precision, threads=args.threads,
                contact_force=args.contact_force,
                integrator=args.integrator, bin_width=args.bin_width, interval=args.interval,
                thermo_interval=args.thermo_interval, n_max=args.n_max,
                current_interval=args.current_interval,
                checkpoint_interval=args.checkpoint_interval, trajectory=args.trajectory,
                output=out, overwrite=args.overwrite, progress=not args.no_progress)
    except ValueError as exc:  # PackingError, PlatformError and run_impulse's own checks
        return _fail(exc, EXIT_USAGE)
    except FileExistsError:  # the run file is created once every input has been checked
        return _fail(f"--out {out} exists; pass --overwrite to replace it, or choose "
                     f"another --out", EXIT_USAGE)
    except (DomainError, openmm.OpenMMException) as exc:
        return _fail(f"{exc} (reports up to the failure are in {out})"
                     if out.exists() else exc, EXIT_FAILURE)
    except KeyboardInterrupt:
        return _fail(f"interrupted; reports up to then are in {out}" if out.exists()
                     else "interrupted", 130)
    print(run.summary())
    return 0


def _resume(args):
    try:
        run = resume_run(args.run, progress=not args.no_progress)
    except (ValueError, FileNotFoundError) as exc:
        return _fail(exc, EXIT_USAGE)
    except (DomainError, openmm.OpenMMException) as exc:
        return _fail(f"{exc} (reports up to the failure are in {args.run})", EXIT_FAILURE)
    except KeyboardInterrupt:
        return _fail(f"interrupted; reports up to then are in {args.run}", 130)
    print(run.summary())
    return 0


def _build_plugin(args):
    from .engine import plugin

    try:
        path = plugin.build(rebuild=args.rebuild, verbose=args.verbose)
        plugin.load(allow_build=False)
    except plugin.PluginUnavailable as error:
        print(f"{PROG} build-plugin: {error}", file=sys.stderr)
        return 1
    print(f"Hertz plugin: {path}")
    print(f"device kernels: {', '.join(plugin.device_platforms()) or 'none'}")
    return 0


def _platforms(args):
    names = sorted(available_platforms(),
                   key=lambda n: -openmm.Platform.getPlatformByName(n).getSpeed())
    from .engine import plugin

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


def _run_protocol(args):
    from .paper import registry

    try:
        return registry.run(args.protocol, args.options)
    except SystemExit as exc:  # the protocol's --help and usage errors
        code = exc.code
        return 0 if code is None else code if isinstance(code, int) else EXIT_USAGE
    except (ValueError, FileNotFoundError) as exc:
        return _fail(exc, EXIT_USAGE)


def _reproduce(args):
    from .paper.report import print_claims
    from .paper.reproduce import reproduce

    try:
        result = reproduce(args.out, quick=args.quick, only=args.only, platform=args.platform,
                           workers=args.workers, scheduler=args.scheduler)
    except (ValueError, FileNotFoundError) as exc:
        return _fail(exc, EXIT_USAGE)
    except RuntimeError as exc:
        return _fail(f"{exc}; finished protocols are kept in {args.out}", EXIT_FAILURE)
    except KeyboardInterrupt:
        return _fail(f"interrupted; finished protocols are kept in {args.out} (rerun to "
                     f"resume)", 130)
    print_claims(result["claims"])
    print(f"-> {result['markdown']}, {result['html']}")
    return 0


def _sweep(args):
    from .workflow.sweep import SCALING_COLUMNS, load_spec, sweep

    try:
        folder = load_spec(args.spec)["out"]
        rows = sweep(args.spec, workers=args.workers, scheduler=args.scheduler,
                     platform=args.platform)
    except (ValueError, FileNotFoundError) as exc:
        return _fail(exc, EXIT_USAGE)
    except KeyboardInterrupt:
        return _fail("interrupted; complete runs are kept (rerun to resume)", 130)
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


def _report(args):
    from .paper.report import print_claims, write_report

    try:
        result = write_report(args.folder)
    except FileNotFoundError as exc:
        return _fail(exc, EXIT_USAGE)
    print_claims(result["claims"])
    print(f"-> {result['markdown']}, {result['html']}")
    return 0


def _render(args):
    from .analysis.render import animate, snapshots

    out = args.out or str(Path(args.run).with_suffix("")) + "_snapshots.png"
    try:
        times = snapshots(args.run, out, fractions=args.fractions)
        if args.animate:
            animate(args.run, args.animate)
    except (ValueError, FileNotFoundError, OSError) as exc:
        return _fail(exc, EXIT_USAGE)
    print(f"-> {out} (t = {', '.join(f'{t:.4g}' for t in times)} τ)"
          + (f", {args.animate}" if args.animate else ""))
    return 0


def _fail(message, status):
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return status


def main(argv=None):
    """Run the ``openmm-granular`` command.

    Parameters
    ----------
    argv : list of str, optional
        Arguments after the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0 on success (and for ``--help``, ``--version``), 2 for a usage error
        or a bad input, 1 for a run that failed once started, 130 when interrupted.
    """
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # --help, --version and usage errors
        code = exc.code
        return 0 if code is None else code if isinstance(code, int) else EXIT_USAGE
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())
