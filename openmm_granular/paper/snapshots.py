"""Pictures of the grains: a disordered lattice and a jammed packing hit by an impulse.

The paper's Fig. 1 is a schematic; these are the simulated grains, each disk to scale and
coloured by |v|/U_p (log scale), at three moments of one run each: the solitary wave, its
decay into smaller waves, the noisy state it leaves behind
(:func:`openmm_granular.analysis.render.snapshots`).  Two runs: a hexagonal lattice with strong
mass disorder (as in Fig. 2b) and a jammed packing at P ≈ 1e-6 cut open in x (Fig. 2c),
each with an mdtraj trajectory beside its run file (``openmm-granular render RUN
--animate movie.gif`` animates it).

Parameters come from ``snapshots.toml``; ``--quick`` applies its ``[quick]`` table.
Reduced units: σ, m, K, τ.  Usage::

    openmm-granular run snapshots [--quick] [--config FILE] [--out runs/snapshots]
"""

from pathlib import Path

import numpy as np

from .. import engine as g
from .. import __version__
from . import protocol
from ..engine.model.impulse import crossing_time
from ..engine.model.jamming import open_x
from ..workflow.products import jammed_packing, run_file
from ..workflow.store import Store
from ..analysis.render import snapshots


KEYS = dict(
    hexagonal=dict(nx=int, ny=int, epsilon=float, mass_distribution=str, seed=int,
                   impact_speed=float, duration_factor=float, frames=int, platform=str,
                   room=list),
    jammed=dict(n=int, pressure=float, aspect=float, seed=int, force_tolerance=float,
                impact_speed=float, duration_factor=float, frames=int, platform=str,
                room=list),
)
#: The table of ``--quick`` overrides for each table.
QUICK = dict(hexagonal="quick", jammed="quick_jammed")


def load_parameters(path, table, *, quick=False):
    """One table of the parameter file, updated by its quick table, checked key by key."""
    return protocol.load_parameters(path, KEYS[table], table=table, quick=quick,
                                    quick_table=QUICK[table],
                                    tables=set(QUICK) | set(QUICK.values()))


def _run(name, packing, p, store, progress):
    """The impulse run of one packing, with its trajectory, from the store; its path."""
    duration = p["duration_factor"] * crossing_time(packing, p["impact_speed"])
    dt = g.default_timestep(p["impact_speed"], packing.masses)
    steps = int(np.ceil(duration / dt))
    every = max(1, steps // p["frames"])
    spec = g.RunSpec.build(packing, p["impact_speed"], steps=steps, dt=dt, interval=every,
                           platform=p["platform"], trajectory="trajectory.h5",
                           trajectory_interval=every)
    run, _ = run_file(store, packing, spec, label=name, progress=progress)
    return Path(run.path)


def main(name="snapshots", argv=None):
    """Run both packings and draw their snapshots."""
    args = protocol.parser(name).parse_args(argv)
    h = load_parameters(args.config, "hexagonal", quick=args.quick)
    j = load_parameters(args.config, "jammed", quick=args.quick)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = protocol.output_name("snapshots", args.quick)
    lattice = g.hexagonal(h["nx"], h["ny"], mass_disorder=h["epsilon"],
                          mass_distribution=h["mass_distribution"], seed=h["seed"],
                          room=tuple(h["room"]))
    packing = open_x(jammed_packing(Store(out / "store"), j["n"], j["pressure"],
                                    aspect=j["aspect"], seed=j["seed"],
                                    force_tolerance=j["force_tolerance"]),
                     room=tuple(j["room"]))
    records = {}
    store = Store(out / "store")
    for name, p, q in (("hexagonal", lattice, h), ("jammed", packing, j)):
        run = _run(f"{stem}-{name}", p, q, store, not args.no_progress)
        label = (f"hexagonal {h['nx']}×{h['ny']}, ε = {h['epsilon']:g}" if name == "hexagonal"
                 else f"jammed, N = {packing.n}, P = {j['pressure']:g}")
        times = snapshots(run, out / f"{stem}_{name}.png",
                          title=f"{label}, U_p = {q['impact_speed']:g}: the solitary wave, "
                                f"its decay, the noisy state")
        records[name] = dict(run=str(run.relative_to(out)), n=p.n, times=times)
    protocol.write_summary(out / f"{stem}.json", dict(
        protocol="snapshots", quick=args.quick, version=__version__,
        parameters=dict(hexagonal=h, jammed=j), units=dict(times="tau"), runs=records), config=args.config)
    print(f"-> {out / stem}.json, {out / stem}_hexagonal.png, {out / stem}_jammed.png")
    return 0

