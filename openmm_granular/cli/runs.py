"""``openmm-granular impulse`` and ``resume``: one impulse run, written to a run file.

Reduced units throughout: lengths in σ, masses in m, energies in K, time in τ.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

from .common import COUNT, EXIT_FAILURE, EXIT_USAGE, NONNEGATIVE, POSITIVE, PROG, SEED, fail

__all__ = ["add"]

#: Default lattice sizes of ``openmm-granular impulse`` (a run of a few seconds).
DEFAULT_NX, DEFAULT_NY, DEFAULT_N = 60, 8, 100
#: Least room left of the packing and right of it, in σ (the lattice builders' default).
DEFAULT_ROOM = (1.0, 10.0)
#: Room on either side, in units of U_p × duration (see :func:`_roomy_packing`).
ROOM_SPEEDS = 2.0


def add(commands):
    """Register ``impulse`` and ``resume``."""
    p = commands.add_parser(
        "impulse", help="hit the leftmost bin of a packing and integrate (writes a run file)",
        description="Give every grain of the leftmost bin the speed U_p along x, integrate "
        "the Newtonian (energy-conserving) dynamics with OpenMM and stream the bin-averaged "
        "velocity profile and the energies into an HDF5 run file.  Reduced units: σ, m, K, τ.")
    _packing_options(p.add_argument_group("packing"))
    _run_options(p.add_argument_group("run"))
    _output_options(p.add_argument_group("output"))
    p.set_defaults(handler=_impulse)

    p = commands.add_parser(
        "resume", help="continue an interrupted run file from its last checkpoint",
        description="Rebuild an interrupted run from the packing and parameters in its run "
        "file, restore its last checkpoint (<RUN>.chk), drop the rows written after it and "
        "continue the same file to the planned end.")
    p.add_argument("run", metavar="RUN", help="run file written by 'openmm-granular impulse'")
    p.add_argument("--platform", default=None, metavar="NAME",
                   help="the run's own platform only (recorded in RUN): a checkpoint loads "
                   "only on the platform that wrote it")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=_resume)


def _packing_options(g):
    """The options that build the packing of ``impulse``."""
    from ..engine.model.lattices import ORIENTATIONS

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
    g.add_argument("--epsilon", type=NONNEGATIVE, default=0.0, metavar="EPS",
                   help="mass disorder ε: standard deviation of the relative grain mass "
                   "m_i = 1 + ε ξ_i, in m; the package's mass_disorder (default 0: uniform)")
    g.add_argument("--mass-distribution", choices=("normal", "truncated"), default="normal",
                   help="normal, or normal truncated to [0.1, 1.9] m; the package's "
                   "mass_distribution (default: normal)")
    g.add_argument("--seed", type=SEED, help="seed of the masses (default: drawn, and "
                   "recorded in the run file)")


def _run_options(g):
    """The options of the run itself (impulse, time step, platform, force)."""
    from ..engine.model.impulse import DEFAULT_IMPACT_SPEED
    from ..engine.law.integrators import MIN_STEPS_PER_COLLISION, STEPS_PER_COLLISION
    from ..engine.law.plugin import CONTACT_FORCES
    from ..engine.run.simulation import INTEGRATORS
    from ..engine.law.system import PRECISIONS

    g.add_argument("--up", type=POSITIVE, default=DEFAULT_IMPACT_SPEED, metavar="U_P",
                   help=f"impact speed U_p in σ/τ (default {DEFAULT_IMPACT_SPEED:g})")
    length = g.add_mutually_exclusive_group()
    length.add_argument("--time", type=POSITIVE, metavar="T",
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
                   help="leapfrog Verlet (velocities synchronised when read) or velocity "
                   "Verlet: the same trajectory (default: verlet)")
    g.add_argument("--contact-force", choices=CONTACT_FORCES,
                   help="the Hertz force: the native plugin, OpenMM's CustomNonbondedForce, "
                   "or auto (the plugin on Reference and CPU when it builds, and on GPU "
                   "platforms with its device kernel; default: $GRANULAR_CONTACT_FORCE or auto)")


def _output_options(g):
    """The options of what is written, and how often."""
    g.add_argument("--bin-width", type=POSITIVE, default=None, metavar="W",
                   help="bin width along x in σ, bins from the leftmost grain (default: one "
                   "grain spacing, √3/2 σ in 'layers' and 1 σ otherwise, centred on the "
                   "layers, so the impulse hits one layer)")
    g.add_argument("--interval", type=COUNT, metavar="K",
                   help="time steps between bin-profile reports (default: about 200 reports "
                   "per run)")
    g.add_argument("--thermo-interval", type=COUNT, metavar="K",
                   help="time steps between energy/stress reports (default: --interval)")
    g.add_argument("--n-max", type=COUNT, metavar="N",
                   help="also stream the current densities j(k), k = 2πn/L_x, n = 1…N "
                   "(default: off)")
    g.add_argument("--current-interval", type=COUNT, metavar="K",
                   help="time steps between current-density reports (default: --interval)")
    g.add_argument("--checkpoint-interval", type=COUNT, metavar="K",
                   help="time steps between checkpoints beside the run file, for "
                   "'openmm-granular resume' (default: ten per run)")
    g.add_argument("--trajectory", metavar="PATH",
                   help="also write the full trajectory (mdtraj HDF5, synchronous velocities)")
    g.add_argument("--out", default="impulse.h5", metavar="PATH",
                   help="run file to write (default: impulse.h5)")
    g.add_argument("--overwrite", action="store_true", help="replace an existing run file")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")


def _packing(args, *, room=DEFAULT_ROOM, seed=None):
    """The packing the options describe; refuses options of the other kind of packing."""
    from ..engine.model.lattices import ORIENTATIONS, chain, hexagonal

    seed = args.seed if seed is None else seed
    if args.packing == "chain":
        extra = [f"--{k}" for k in ("nx", "ny", "orientation") if getattr(args, k) is not None]
        if extra:
            raise ValueError(f"{', '.join(extra)} {'apply' if len(extra) > 1 else 'applies'} "
                             f"to --packing hexagonal only; a chain takes --n")
        return chain(DEFAULT_N if args.n is None else args.n, mass_disorder=args.epsilon,
                     mass_distribution=args.mass_distribution, seed=seed, room=room)
    if args.n is not None:
        raise ValueError("--n applies to --packing chain only; a hexagonal lattice takes "
                         "--nx and --ny")
    return hexagonal(DEFAULT_NX if args.nx is None else args.nx,
                     DEFAULT_NY if args.ny is None else args.ny,
                     orientation=args.orientation or ORIENTATIONS[0],
                     mass_disorder=args.epsilon, mass_distribution=args.mass_distribution,
                     seed=seed, room=room)


def _duration(args, packing):
    """The run's simulated time in τ, as ``run_impulse`` will resolve it from the options."""
    from ..engine.law.integrators import default_timestep
    from ..engine.model.impulse import crossing_time
    from ..engine.run.impulse_run import DEFAULT_CROSSINGS

    if args.time is not None:
        return args.time
    if args.steps is not None:
        dt = args.dt if args.dt is not None else default_timestep(args.up, packing.masses)
        return args.steps * dt
    return DEFAULT_CROSSINGS * crossing_time(packing, args.up)


def _roomy_packing(args):
    """The packing, with room on either side for everything the run can throw out.

    NOTE: the room behind the impact and past the far end is ``ROOM_SPEEDS`` × U_p ×
    the duration (at least :data:`DEFAULT_ROOM`).  A whole layer cannot move faster than
    U_p for long (it would hold more than the injected energy, ½ M_layer U_p²), and the
    factor 2 covers light layers (ε) and single grains; empty room costs a few empty bins
    past the far end, nothing else.  With the fixed room (1 σ, 10 σ), the default run
    of ``--nx 2400 --ny 4`` stopped at 2136 τ when the first layer, kicked back, left the
    box, and ``--nx 400 --ny 20 --time 20000`` at 1800 τ.
    """
    packing = _packing(args)
    room = ROOM_SPEEDS * args.up * _duration(args, packing)
    if room <= min(DEFAULT_ROOM):
        return packing
    return _packing(args, room=tuple(max(r, room) for r in DEFAULT_ROOM), seed=packing.seed)


def _check_output(out):
    from ..workflow.store import check_writable

    if out.is_dir():
        raise ValueError(f"--out {out} is a folder; give a file name")
    check_writable(out.parent, "the folder of --out")  # a file where a folder should be
    if not out.parent.is_dir():
        raise ValueError(f"--out {out}: folder {out.parent} does not exist")


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """Warnings as one line, printed above the progress bar."""
    from tqdm.auto import tqdm

    tqdm.write(f"{PROG}: warning: {message}", file=sys.stderr)


def _impulse(args):
    import openmm

    from ..engine.reports.reporters import DomainError
    from ..engine.run.impulse_run import run_impulse

    out = Path(args.out)
    try:
        _check_output(out)
        packing = _roomy_packing(args)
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
        return fail(exc, EXIT_USAGE)
    except FileExistsError:  # the run file is created once every input has been checked
        return fail(f"--out {out} exists; pass --overwrite to replace it, or choose "
                     f"another --out", EXIT_USAGE)
    except (DomainError, openmm.OpenMMException, OSError) as exc:  # OSError: a full disk
        return fail(f"{exc} (reports up to the failure are in {out})"
                    if out.exists() else exc, EXIT_FAILURE)
    except KeyboardInterrupt:
        return fail(f"interrupted; reports up to then are in {out}" if out.exists()
                     else "interrupted", 130)
    print(run.summary())
    return 0


def _resume(args):
    import openmm

    from ..engine.reports.reporters import DomainError
    from ..engine.run.impulse_run import resume_run

    try:
        run = resume_run(args.run, progress=not args.no_progress, platform=args.platform)
    except (ValueError, FileNotFoundError) as exc:
        return fail(exc, EXIT_USAGE)
    except (DomainError, openmm.OpenMMException, OSError) as exc:
        return fail(f"{exc} (reports up to the failure are in {args.run})", EXIT_FAILURE)
    except KeyboardInterrupt:
        return fail(f"interrupted; reports up to then are in {args.run}", 130)
    print(run.summary())
    return 0
