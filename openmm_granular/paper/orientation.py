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
perturbations grown from round-off, and both numbers come out larger.  Those round-off
amplitudes depend on the CPU's vector unit, so they are reported, not tested.

The instability itself is measured apart, on the Reference platform (double precision):
every grain gets a seeded random transverse velocity of rms ``perturbation`` × U_p on
top of the impulse, and the transverse kinetic energy T_y(t) = Σ m v_y²/2 (from the
kinetic stress) is followed for ``transverse_steps``: its growth max T_y / T_y(0) is of
order 10 in "layers" (the seed's energy redistributed, no instability) and 10⁴-10⁷ in
"rows" (measured, 60 × 8 over 200 τ: 12 against 1.5e7).  This is why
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
from ..engine.model.lattices import ORIENTATIONS



#: Keys of the ``[run]`` table and their types.
KEYS = dict(nx=int, ny=int, impact_speed=float, dt=float, steps=int, interval=int,
            platforms=list, threads=int, contact_force=str, perturbation=float,
            perturbation_seed=int, transverse_steps=int)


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


def transverse_growth(orientation, p):
    """The growth of a seeded transverse perturbation on the Reference platform.

    Parameters
    ----------
    orientation : {"layers", "rows"}
    p : dict
        The run parameters (``perturbation``: rms v_y of the seed in U_p;
        ``perturbation_seed``; ``transverse_steps``; ``dt``, ``interval``).

    Returns
    -------
    dict
        ``time`` (τ) and ``transverse_energy`` (T_y, K) at every report, and ``growth``:
        max T_y / T_y(0).
    """
    from ..engine.runfile.writer import MemoryWriter
    from ..engine.reports.reporters import ThermoReporter
    from ..engine.run.impulse_run import RunSpec
    from ..engine.reports.state import set_velocities

    packing = hexagonal(p["nx"], p["ny"], orientation=orientation)
    u = p["impact_speed"]
    spec = RunSpec.build(packing, u, dt=p["dt"], steps=p["transverse_steps"],
                         interval=p["interval"], platform="Reference")
    simulation = spec.simulation(packing)
    v0 = spec.initial_velocities(packing)
    rng = np.random.default_rng(p["perturbation_seed"])
    v0[:, 1] += p["perturbation"] * u * rng.standard_normal(packing.n)
    set_velocities(simulation, v0)
    writer = MemoryWriter()
    thermo = ThermoReporter(writer, p["interval"], packing)
    thermo.declare()
    state = simulation.context.getState(getPositions=True, getVelocities=True,
                                        getForces=True, getEnergy=True)
    thermo.report(simulation, state)
    simulation.reporters.append(thermo)
    simulation.step(spec.steps)
    rows = writer.arrays()["thermo"]
    area = float(np.prod(packing.box))
    energy = 0.5 * area * rows["stress_kinetic"][:, 1, 1]  # Σ m v_y² / 2
    return dict(time=rows["time"].tolist(), transverse_energy=energy.tolist(),
                growth=float(energy.max() / energy[0]))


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
    for o in ORIENTATIONS:
        results[o]["transverse"] = transverse_growth(o, p)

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

    print(f"\nseeded transverse perturbation, rms v_y = {p['perturbation']:g} U_p, Reference, "
          f"{p['transverse_steps']} steps (t = {p['transverse_steps'] * p['dt']:.4g} τ):")
    for o, r in results.items():
        print(f"{o:<12} growth of T_y = Σ m v_y²/2: {r['transverse']['growth']:.3g}")

    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"{protocol.output_name('orientation', args.quick)}.json"
    record = dict(protocol="orientation", quick=args.quick, parameters=p,
                  units=dict(impact_speed="sigma/tau", dt="tau", t_max_dvx="tau",
                             max_dvx="U_p", max_vy="U_p", wall="s", time="tau",
                             transverse_energy="K", perturbation="U_p"),
                  version=__version__, openmm_version=openmm.__version__,
                  results=results)
    protocol.write_summary(path, record, config=args.config)
    print(f"-> {path}")
    return 0

