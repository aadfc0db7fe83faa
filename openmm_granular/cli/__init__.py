"""The ``openmm-granular`` command.

::

    openmm-granular impulse [options]   hit a packing with an impulse, write a run file
    openmm-granular resume RUN          continue an interrupted run from its checkpoint
    openmm-granular build-plugin        compile the native Hertz force now
    openmm-granular platforms           list the OpenMM platforms that load here
    openmm-granular run NAME [options]  one protocol of the paper ('run --help' lists them)
    openmm-granular reproduce [options] every protocol of the paper, then the report
    openmm-granular sweep SPEC          parameters × seeds on Dask, an index of results
    openmm-granular report DIR          rebuild the report from DIR without rerunning
    openmm-granular render RUN          pictures (and an animation) of a run's grains
    openmm-granular --version

Every command's ``--help`` (``-h``) says what it takes and exits 0.

Messages (what is made or reused, a sweep's size, a protocol finished and the time left)
are the package's ``logging`` records (:mod:`openmm_granular.workflow.messages`), shown
one a line on stderr as ``[HH:MM:SS] message``: ``INFO`` and above by default, only
warnings with ``--quiet`` (which also turns the progress bars off), ``DEBUG`` too with
``--verbose`` (``openmm-granular --quiet sweep SPEC``: before the command).

User errors (a bad value, an unavailable platform, a time step beyond the stability
limit, an existing output file) end with one line ``openmm-granular: error: ...`` on
stderr and exit status 2; the package's own ``ValueError`` messages (``PackingError``,
``PlatformError``, ...) are printed unchanged.  A run that fails once started (a grain
leaves the domain, OpenMM fails, the disk is full) exits with status 1; the run file keeps
the reports written up to then.  Output folders are checked for writing before anything
runs; an OS error (a full disk, a read-only folder, a file where a folder is needed) is
one line, never a traceback.

Reduced units throughout: lengths in σ (mean diameter), masses in m (mean mass),
energies in K, time in τ = σ (m/K)^{1/2}, velocities in σ/τ.
"""

from __future__ import annotations

import logging
import sys

from .. import __version__
from . import paper, runs, tools
from .common import EXIT_FAILURE, EXIT_USAGE, PROG, Parser, fail, os_message

__all__ = ["main"]


def _parser():
    import openmm

    parser = Parser(prog=PROG, description="Fragile granular matter (Hertzian disks at "
                    "zero pressure) simulated with OpenMM.  Reduced units: σ (mean "
                    "diameter), m (mean mass), K (contact stiffness), τ = σ (m/K)^{1/2}.")
    parser.add_argument("--version", action="version",
                        version=f"%(prog)s {__version__} (OpenMM {openmm.__version__})")
    talk = parser.add_mutually_exclusive_group()
    talk.add_argument("-q", "--quiet", dest="log_level", action="store_const",
                      const=logging.WARNING, default=logging.INFO,
                      help="warnings and errors only, and no progress bars")
    talk.add_argument("-v", "--verbose", dest="log_level", action="store_const",
                      const=logging.DEBUG, help="debug messages too (which Dask client, ...)")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                     parser_class=Parser)
    for room in (runs, tools, paper):
        room.add(commands)
    return parser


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
    from ..workflow.messages import console

    if args.log_level > logging.INFO:  # --quiet: no progress bars either
        if hasattr(args, "no_progress"):
            args.no_progress = True
        if getattr(args, "protocol", None) is not None:  # 'run NAME': the protocol's option
            args.options = [*args.options, "--no-progress"]
    with console(args.log_level):
        try:
            return args.handler(args)
        except OSError as exc:  # a full disk, a read-only or lost folder: one line
            return fail(os_message(exc), EXIT_FAILURE)


if __name__ == "__main__":
    sys.exit(main())
