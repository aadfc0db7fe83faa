"""Which way should the hexagonal lattice face the impact: "layers" or "rows"?

For each orientation, the same impulse into the same uniform lattice (same dt, same
number of steps) is integrated on two platforms, Reference (double precision) and CPU
(mixed), and two numbers are reported:

* max |Δv_x| / U_p: the largest difference between the two platforms' bin profiles
  v_x(x, t), over all bins and reports;
* max |v_y| / U_p: the largest bin-mean transverse velocity, on each platform.

In "layers" a planar wave is one-dimensional by symmetry: v_y stays at round-off (exactly
0 on Reference) and the platforms differ only by the CPU platform's accumulated
single-precision force error (so the runs use the ``CustomNonbondedForce``, whose CPU
path is single precision: the native plugin computes in double on both).  In "rows" the planar wave is unstable to transverse
perturbations grown from round-off, and both numbers come out larger.  This is why
``hexagonal(orientation="layers")`` is the default.

Parameters come from ``config/orientation.toml`` (package data); ``--quick`` applies its
``[quick]`` table, a run of about ten seconds.  Output: a table on stdout and
``<out>/orientation.json`` (``orientation-quick.json`` with ``--quick``).

Reduced units throughout: σ, m, K, τ; velocities in σ/τ.

Usage::

    openmm-granular run orientation [--quick] [--config FILE] [--out runs/orientation]
"""

from __future__ import annotations


import numpy as np
import openmm

from .. import __version__
from ..engine import hexagonal, run_impulse
from . import protocol
from ..engine.lattices import ORIENTATIONS



#: Keys of the ``[run]`` table and their types.
KEYS = dict(nx=int, ny=int, impact_speed=float, dt=float, steps=int, interval=int,
            platforms=list, threads=int, contact_force=str)


def load_parameters(path, *, quick=False):
    """The ``[run]`` table of a TOML file, updated by ``[quick]`` if ``quick``, checked."""
    return protocol.load_parameters(path, KEYS, table="run", quick=quick)


def compare(orientation, p):
    """Run one orientation on every platform of ``p`` and compare with the first.

    Parameters
    ----------
    orientation : {"layers", "rows"}
    p : dict
        The run parameters (see ``orientation.toml``).

    Returns
    -------
    dict
        ``n``, ``max_dvx`` (max |Δv_x|/U_p against the first platform, per other
        platform), ``t_max_dvx`` (τ, when it occurs), ``max_vy`` (max |v_y|/U_p per
        platform), ``drift`` (max |ΔE/E| per platform) and ``wall`` (s per platform).
    """
    packing = hexagonal(p["nx"], p["ny"], orientation=orientation)
    u = p["impact_speed"]
    runs = {name: run_impulse(packing, u, dt=p["dt"], steps=p["steps"],
                              interval=p["interval"], platform=name,
                              threads=p.get("threads") if name == "CPU" else None,
                              contact_force=p["contact_force"])
            for name in p["platforms"]}
    first, *others = p["platforms"]
    ref = runs[first].streams["bins"]
    out = dict(n=packing.n, max_dvx={}, t_max_dvx={}, max_vy={}, drift={}, wall={})
    for name in others:
        dvx = np.abs(runs[name].streams["bins"]["vx"] - ref["vx"]) / u
        dvx = np.where(np.isnan(dvx), -np.inf, dvx)  # bins empty on either platform
        row, _ = np.unravel_index(np.argmax(dvx), dvx.shape)
        out["max_dvx"][name] = float(dvx.max())
        out["t_max_dvx"][name] = float(ref["time"][row])
    for name, run in runs.items():
        out["max_vy"][name] = float(np.nanmax(np.abs(run.streams["bins"]["vy"]))) / u
        out["drift"][name] = run.energy_drift
        out["wall"][name] = run.wall_seconds
    return out


def main(name="orientation", argv=None):
    """Run the comparison; print the table and write the JSON file.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``).
    """
    parser = protocol.parser(name, quick_help="apply the [quick] table: a smaller, shorter run (~10 s)")
    args = parser.parse_args(argv)
    p = load_parameters(args.config, quick=args.quick)
    if len(p["platforms"]) < 2:
        parser.error("the parameter file must name at least two platforms")
    first, *others = p["platforms"]

    results = {o: compare(o, p) for o in ORIENTATIONS}

    print(f"{p['nx']}×{p['ny']} hexagonal, U_p = {p['impact_speed']:g} σ/τ, "
          f"dt = {p['dt']:g} τ, {p['steps']} steps (t = {p['steps'] * p['dt']:.4g} τ); "
          f"Δ against {first}")
    head = (f"{'orientation':<12} {'N':>5} {'platform':<10} {'max|Δv_x|/U_p':>14} "
            f"{'at t (τ)':>9} {'max|v_y|/U_p':>13} {'max|ΔE/E|':>10} {'wall (s)':>9}")
    print(head)
    print("-" * len(head))
    for o, r in results.items():
        for name in p["platforms"]:
            dvx = f"{r['max_dvx'][name]:.2e}" if name in others else "-"
            t = f"{r['t_max_dvx'][name]:.4g}" if name in others else "-"
            print(f"{o:<12} {r['n']:>5} {name:<10} {dvx:>14} {t:>9} "
                  f"{r['max_vy'][name]:>13.2e} {r['drift'][name]:>10.2e} "
                  f"{r['wall'][name]:>9.1f}")

    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"{protocol.output_name('orientation', args.quick)}.json"
    record = dict(protocol="orientation", quick=args.quick, parameters=p,
                  units=dict(impact_speed="sigma/tau", dt="tau", t_max_dvx="tau",
                             max_dvx="U_p", max_vy="U_p", wall="s"),
                  version=__version__, openmm_version=openmm.__version__,
                  results=results)
    protocol.write_summary(path, record, config=args.config)
    print(f"-> {path}")
    return 0

