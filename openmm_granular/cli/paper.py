"""``openmm-granular run``, ``reproduce`` and ``report``: the paper's protocols.

Reduced units throughout: σ, m, K, τ.
"""

from __future__ import annotations

import argparse
import sys

from .common import EXIT_FAILURE, EXIT_USAGE, dask_options, fail, os_message

__all__ = ["add"]


def add(commands):
    """Register ``run``, ``reproduce`` and ``report``."""
    from ..paper import registry

    p = commands.add_parser(
        "run", help="run one protocol of the paper (fig2a, fig3b, chain_1d, ...)",
        description="Run one protocol of the paper with its packaged parameter file (or "
        "--config FILE) into --out DIR; --quick applies the file's [quick] table.  'run "
        "NAME --help' lists the options of protocol NAME.",
        epilog=_protocol_table(registry.PROTOCOLS),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("protocol", metavar="NAME", nargs="?", choices=registry.names(),
                   help="the protocol, one of those listed below")
    p.add_argument("options", nargs=argparse.REMAINDER,
                   help="the protocol's own options: [--quick] [--config FILE] [--out DIR] "
                   "('run NAME --help' lists them)")
    p.set_defaults(handler=_run_protocol, help_text=p.format_help())


    p = commands.add_parser(
        "reproduce", help="run every protocol of the paper and write the report",
        description="Run the paper's protocols (Fig. 2a, its inset, 2b, 2c, the 1D appendix "
        "checks, Fig. 3a-c, the fluid state, and snapshots of the grains) into DIR, skipping "
        "those already complete there, then write DIR/report.md and DIR/report.html: each "
        "claim of the paper beside our measurement. --quick (the default): about "
        f"{_minutes(registry.typical_minutes(quick=True))} min on 2 cores; --full: the paper's "
        f"sizes, about {_minutes(registry.typical_minutes(quick=False))} min on 2 cores one "
        "protocol at a "
        "time, about half that with --workers 2.")
    size = p.add_mutually_exclusive_group()
    size.add_argument("--quick", dest="quick", action="store_true", default=True,
                      help="smaller systems, fewer seeds, same code (default)")
    size.add_argument("--full", dest="quick", action="store_false",
                      help="the paper's sizes (N = 4000, long records)")
    p.add_argument("--out", default="reproduction", metavar="DIR",
                   help="output folder (default: reproduction)")
    p.add_argument("--platform", default=None, metavar="NAME",
                   help="OpenMM platform for every protocol (default: each parameter file's)")
    dask_options(p, 1, "protocol groups run at once on a local Dask cluster of N "
                  "processes (default 1: in this process)")
    p.add_argument("--only", default=None, metavar="LIST",
                   help="comma-separated protocols, e.g. fig2a,fig3b (default: all)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bars in the protocols (--quiet implies it)")
    p.set_defaults(handler=_reproduce)


    p = commands.add_parser(
        "report", help="rebuild the report from a reproduction folder, without rerunning",
        description="Read the protocol summaries (JSON) under DIR and write DIR/report.md "
        "and DIR/report.html.")
    p.add_argument("folder", metavar="DIR", help="a folder written by 'reproduce'")
    p.set_defaults(handler=_report)


def _minutes(minutes):
    """Minutes rounded half up, as the pages quote them (2.5 is "about 3")."""
    return int(minutes + 0.5)


def _protocol_table(protocols):
    """The protocols as a table for ``run --help``: name, figure of the paper, what it does."""
    width = max(len(p.name) for p in protocols)
    rows = [f"  {p.name:<{width}}  {p.figure + ': ' if p.figure else ''}{p.title}"
            for p in protocols]
    return "protocols:\n" + "\n".join(rows)


def _run_protocol(args):
    from ..paper import registry

    if args.protocol is None:  # 'run' alone: what it takes, and a usage error
        sys.stderr.write(args.help_text)
        return fail("name a protocol (see the list above)", EXIT_USAGE)
    try:
        return registry.run(args.protocol, args.options)
    except SystemExit as exc:  # the protocol's --help and usage errors
        code = exc.code
        return 0 if code is None else code if isinstance(code, int) else EXIT_USAGE
    except (ValueError, FileNotFoundError) as exc:
        return fail(exc, EXIT_USAGE)
    except OSError as exc:  # a full disk, a lost folder: what was published is kept
        return fail(f"{os_message(exc)} (complete products are kept in the store and "
                    f"reused by a rerun)", EXIT_FAILURE)


def _reproduce(args):
    from ..paper.report import print_claims
    from ..paper.reproduce import reproduce

    try:
        result = reproduce(args.out, quick=args.quick, only=args.only, platform=args.platform,
                           workers=args.workers, scheduler=args.scheduler,
                           progress=not args.no_progress)
    except (ValueError, FileNotFoundError) as exc:
        return fail(exc, EXIT_USAGE)
    except RuntimeError as exc:
        return fail(f"{exc}; finished protocols are kept in {args.out}", EXIT_FAILURE)
    except KeyboardInterrupt:
        return fail(f"interrupted; finished protocols are kept in {args.out} (rerun to "
                     f"resume)", 130)
    print_claims(result["claims"])
    print(f"-> {result['markdown']}, {result['html']}")
    return 0


def _report(args):
    from ..paper.report import print_claims, write_report

    try:
        result = write_report(args.folder)
    except FileNotFoundError as exc:
        return fail(exc, EXIT_USAGE)
    print_claims(result["claims"])
    print(f"-> {result['markdown']}, {result['html']}")
    return 0
