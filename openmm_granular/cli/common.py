"""What every command of ``openmm-granular`` shares: one-line errors, checked options.

Reduced units throughout: σ, m, K, τ.
"""

from __future__ import annotations

import argparse
import math
import sys

__all__ = ["PROG", "EXIT_USAGE", "EXIT_FAILURE", "Parser", "checked", "dask_options", "fail",
           "os_message",
           "NONNEGATIVE", "POSITIVE", "COUNT", "SEED"]

PROG = "openmm-granular"

#: Exit status of a usage error or a bad input.
EXIT_USAGE = 2

#: Exit status of a run that failed once started.
EXIT_FAILURE = 1


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line, ``openmm-granular: error: ...``."""

    def error(self, message):
        self.exit(EXIT_USAGE, f"{PROG}: error: {message} (see '{self.prog} --help')\n")


def checked(convert, test, allowed):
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
NONNEGATIVE = checked(float, lambda v: math.isfinite(v) and v >= 0, "a finite number >= 0")
POSITIVE = checked(float, lambda v: math.isfinite(v) and v > 0, "a finite number > 0")
COUNT = checked(int, lambda v: v >= 1, "an integer >= 1")
SEED = checked(int, lambda v: v >= 0, "an integer >= 0")


def dask_options(p, workers, help):
    """``--workers N`` (a local Dask cluster) or ``--scheduler ADDRESS``, not both."""
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=checked(int, lambda v: v >= 1, ">= 1"),
                       default=workers, metavar="N", help=help)
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="a running Dask scheduler (tcp://host:8786) whose workers see "
                       "the same file system (default: Dask's configured scheduler-address, "
                       "e.g. $DASK_SCHEDULER_ADDRESS, else a local cluster)")


def fail(message, status):
    """Print ``openmm-granular: error: <message>`` on stderr; return ``status``."""
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return status


def os_message(exc):
    """An OS error as one line: what failed, on which file, and why."""
    import errno

    if exc.strerror is None:  # raised with a message of its own (WriteFailed, ...)
        return str(exc)
    where = " -> ".join(str(f) for f in (exc.filename, exc.filename2) if f is not None)
    hint = {errno.ENOSPC: "; free some space and run it again (complete products are "
                          "kept and reused)",
            errno.EROFS: "; choose a writable --out",
            errno.EACCES: "; choose a writable --out"}.get(exc.errno, "")
    return f"{where + ': ' if where else ''}{exc.strerror}{hint}"
